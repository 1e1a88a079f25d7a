"""Hyperparameter files of the training backends: loading, residual overrides, merging,
``--hyperparams`` and SB3's ``policy_kwargs`` (read without ``eval``)."""

from __future__ import annotations

import pytest
import yaml

from baselines.train.common import HYPERPARAMS_DIR, parse_policy_kwargs
from baselines.train.spec import hyperparams_flags, merge_hyperparams, parse_hyperparams

torch = pytest.importorskip("torch")


def test_residual_overrides_apply_to_residual_runs_only() -> None:
    from baselines.train.sb3 import load_hyperparams, resolve_hyperparams

    raw = load_hyperparams("sac", "MMParkingRandom-v1")
    res = resolve_hyperparams("sac", "MMParkingRandom-v1", residual=True)
    pure = resolve_hyperparams("sac", "MMParkingRandom-v1", residual=False)
    for key, value in raw["residual_overrides"].items():
        assert res[key] == value
        assert pure.get(key) == raw.get(key)
    assert res["time_limit_s"] == 1800 and res["eval_every"] > 0  # the shipped policy's 30 min budget
    assert res["env_kwargs"] == {**raw["env_kwargs"], **raw["residual_env_kwargs"]}
    assert pure["env_kwargs"] == raw["env_kwargs"]
    assert not any(k.startswith("residual_") for k in (*res, *pure))


def _policy_kwargs_entries() -> list[tuple[str, str, str]]:
    out = []
    for path in sorted(HYPERPARAMS_DIR.glob("*.yml")):
        for key, entry in yaml.safe_load(path.read_text()).items():
            if isinstance(entry.get("policy_kwargs"), str):
                out.append((path.name, key, entry["policy_kwargs"]))
    return out


@pytest.mark.parametrize(("file", "key", "text"), _policy_kwargs_entries())
def test_every_policy_kwargs_of_the_files_parses_as_python_reads_it(file: str, key: str, text: str) -> None:
    # the reference is Python itself on the package's own (trusted) files, in a test only
    expected = eval(text, {"__builtins__": {}, "dict": dict, "nn": torch.nn})
    assert parse_policy_kwargs(text, torch.nn) == expected


def test_policy_kwargs_grammar() -> None:
    text = "dict(net_arch=dict(pi=[64, 64], vf=(32,)), activation_fn=nn.ReLU, log_std_init=-0.5, ortho_init=False)"
    assert parse_policy_kwargs(text, torch.nn) == {
        "net_arch": {"pi": [64, 64], "vf": (32,)},
        "activation_fn": torch.nn.ReLU,
        "log_std_init": -0.5,
        "ortho_init": False,
    }
    assert parse_policy_kwargs("{'net_arch': [8], 'x': None}", torch.nn) == {"net_arch": [8], "x": None}
    assert parse_policy_kwargs(None, torch.nn) == {} and parse_policy_kwargs({"a": 1}, torch.nn) == {"a": 1}


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os')",
        "dict(a=__import__('os').system('true'))",
        "dict(a=open('/etc/passwd'))",
        "dict(a=nn.Module)",
        "dict(a=nn.ReLU())",
        "dict(a=nn.modules.activation.ReLU)",
        "dict(a=().__class__)",
        "dict(a=(lambda: 1)())",
        "dict(a=[x for x in range(3)])",
        "dict(**{'a': 1})",
        "dict(a=1 + 2)",
        "dict([('a', 1)])",
        "os.system('true')",
        "[1, 2]",
        "dict(a=",
    ],
)
def test_policy_kwargs_refuses_anything_but_literals(text: str) -> None:
    with pytest.raises(ValueError, match="policy_kwargs"):
        parse_policy_kwargs(text, torch.nn)


def test_hyperparams_flags_round_trip() -> None:
    items = [
        "learning_rate=1e-4",
        "training.lr=0.5",
        "model.fcnet_hiddens=[64, 64]",
        "ent_coef=auto",
        "x=true",
        "y=null",
    ]
    parsed = parse_hyperparams(items)
    assert parsed == {
        "learning_rate": 1e-4,  # a number (YAML 1.1 would have read the string '1e-4')
        "training": {"lr": 0.5},
        "model": {"fcnet_hiddens": [64, 64]},
        "ent_coef": "auto",
        "x": True,
        "y": None,
    }
    assert parse_hyperparams(hyperparams_flags(parsed)) == parsed
    with pytest.raises(ValueError, match="sets inside a value already set"):
        parse_hyperparams(["a=1", "a.b=2"])


def test_merge_hyperparams_merges_nested_entries() -> None:
    hp = {"training": {"lr": 1.0, "gamma": 0.9}, "model": {"fcnet_hiddens": [8]}, "n": 1}
    merged = merge_hyperparams(hp, {"training": {"lr": 0.5}, "n": 2}, "x.yml")
    assert merged == {"training": {"lr": 0.5, "gamma": 0.9}, "model": {"fcnet_hiddens": [8]}, "n": 2}
    assert hp["training"]["lr"] == 1.0  # not changed in place
    with pytest.raises(ValueError, match="hyperparams n: x.yml holds 1 there, not a mapping"):
        merge_hyperparams(hp, {"n": {"a": 1}}, "x.yml")
