"""``mm-envs plot-training RUN...``: learning curves of training runs (:mod:`baselines.results`)."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]

# the image formats the figure is written in, by the file name's suffix
_FORMATS = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def _image_path(text: str) -> str:
    """``--out``: a file name whose suffix says the image format (matplotlib's rule)."""
    if not text.lower().endswith(_FORMATS):
        raise argparse.ArgumentTypeError(f"{text!r} is no image file name: end it in {', '.join(_FORMATS)}")
    return text


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs plot-training``.

    :param p: the parser to add them to.
    """
    p.add_argument("runs", nargs="+", help="training run directories (with evaluations.json)")
    p.add_argument(
        "--out",
        type=_image_path,
        default="runs/learning_curves.png",
        help="output image, its format by its suffix: .png, .pdf, .svg, .jpg (default runs/learning_curves.png)",
    )
    p.add_argument("--key", choices=("success_rate", "robots_parked"), default="success_rate", help="figure plotted")


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the kernels, so it is imported here, when the command runs).

    :param args: the parsed flags.
    """
    from baselines import results

    return results.run_plot(args)
