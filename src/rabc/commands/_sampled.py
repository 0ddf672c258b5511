"""The sampled-data options shared by ``rabc simulate`` and ``rabc campaign``."""

from __future__ import annotations

import argparse

from ..errors import InputError
from ..simulation.options import SampledOptions

__all__ = ["add_sampled_arguments", "sampled_options"]


def add_sampled_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the sampled-data options to a sub-command's parser.

    ``--sample-time TS`` switches a run to sampled data; the other options need it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser()
    >>> add_sampled_arguments(p)
    >>> a = p.parse_args(["--sample-time", "1e-3", "--noise", "1e-5", "--delay"])
    >>> o = sampled_options(a)
    >>> o.Ts, o.noise, o.delay, o.method
    (0.001, 1e-05, True, 'euler')
    """
    g = parser.add_argument_group(
        "sampled data (a digital controller on a continuous plant; these options replace the "
        "file's sample_time, noise, … of [simulation])")
    g.add_argument("--sample-time", type=float, metavar="TS", default=None,
                   help="run the controller every TS seconds with a zero-order hold")
    g.add_argument("--method", choices=("euler", "rk4"), default=None,
                   help="discretisation of the adaptation laws over one sample (default euler)")
    g.add_argument("--noise", type=float, metavar="STD", default=None,
                   help="standard deviation of Gaussian noise on every measured state")
    g.add_argument("--quantisation", type=float, metavar="Q", default=None,
                   help="quantisation step of the measured states")
    g.add_argument("--saturation", type=float, metavar="VMAX", default=None,
                   help="actuator limit |v| <= VMAX")
    g.add_argument("--rate-limit", type=float, metavar="RATE", default=None,
                   help="actuator slew limit |v_k - v_(k-1)| <= RATE Ts (RATE per second)")
    g.add_argument("--delay", action="store_true", help="one-sample computation delay")
    g.add_argument("--seed", type=int, default=None, help="seed of the noise (default 0)")
    g.add_argument("--truncate", action="store_true",
                   help="allow a sample time that does not divide t_final (the run ends at "
                        "the last whole sample)")


_FLAGS = {"Ts": "--sample-time", "noise": "--noise", "quantisation": "--quantisation",
          "saturation": "--saturation", "rate_limit": "--rate-limit", "seed": "--seed",
          "method": "--method"}


def sampled_options(args: argparse.Namespace) -> SampledOptions | None:
    """The :class:`SampledOptions` of parsed options; ``None`` without ``--sample-time``.

    A sampled-only option without ``--sample-time`` is a ``ValueError``; errors name the
    command-line option (``--noise``), not the Python argument.
    """
    Ts = getattr(args, "sample_time", None)
    given = [flag for flag, val in (("--noise", args.noise), ("--quantisation", args.quantisation),
                                    ("--saturation", args.saturation),
                                    ("--rate-limit", getattr(args, "rate_limit", None)),
                                    ("--method", args.method),
                                    ("--seed", args.seed))
             if val is not None]
    given += [flag for flag, val in (("--delay", args.delay), ("--truncate", args.truncate))
              if val]
    if Ts is None:
        if given:
            raise InputError(f"{', '.join(given)} need(s) --sample-time (a sampled-data run)")
        return None
    values = {"Ts": Ts, "delay": bool(args.delay),
              "truncate": bool(args.truncate), "noise": args.noise,
              "quantisation": args.quantisation, "saturation": args.saturation,
              "rate_limit": getattr(args, "rate_limit", None)}
    values.update({k: v for k, v in (("method", args.method), ("seed", args.seed))
                   if v is not None})
    try:
        return SampledOptions(**values)
    except ValueError as exc:
        name = getattr(exc, "name", "")
        flag = _FLAGS.get(name, name)
        msg = str(exc)
        raise InputError(msg.replace(name, flag, 1) if name and msg.startswith(name)
                         else f"{flag}: {msg}") from None
