"""What a campaign runs: the (seed, controller) runs of one scenario (`RunTask`) and the parsing of `--seeds` and
`--controller` lists."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class RunTask:
    """One run: `scenario` flown by `controller` on the plant seeded with `seed` (docs/campaign.md §1).

    `duration_s`: vehicle seconds to fly (None: the whole scenario); `timeout_wall_s`: the wall-time bound of the
    flight; `run_dir`: where the run's logs, time series, truth log and report.json go; `pin_cpu`: run the plant
    and the autopilot on the first CPU of the executing process's affinity set; `plots`: write the run's own plots;
    `params`: autopilot parameters set for the run (`avvms.param_overrides`, checked)."""

    scenario: str
    seed: int
    controller: str
    estimator: str
    duration_s: float | None
    timeout_wall_s: float
    run_dir: str
    pin_cpu: bool = True
    plots: bool = False
    params: dict[str, int | float] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """The run's name: its result file is `results/<key>.json`."""
        return f"{self.controller}-seed{self.seed}"

    def settings(self) -> dict:
        """The fields that decide the run's figures (a result is reused by `--resume` only if they match)."""
        return {k: v for k, v in asdict(self).items() if k in ("scenario", "seed", "controller", "estimator",
                                                                 "duration_s", "params")}


# a result written before a setting existed was flown with the setting's default (--resume compares it so)
SETTING_DEFAULTS: dict[str, object] = {"params": {}}


def parse_seeds(text: str) -> list[int]:
    """Seeds of a list of integers and inclusive ranges, e.g. "1-30" or "1,4,7-9" (sorted, without repeats)."""
    seeds: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        lo, sep, hi = part.partition("-")
        try:
            first, last = (int(lo), int(hi)) if sep else (int(part), int(part))
        except ValueError:
            raise ValueError(f"--seeds {text!r}: {part!r} is not an integer or a range A-B") from None
        if first < 0 or last < first:
            raise ValueError(f"--seeds {text!r}: {part!r} is not a range of seeds >= 0")
        seeds.update(range(first, last + 1))
    return sorted(seeds)


def parse_controllers(text: str, known: tuple[str, ...]) -> list[str]:
    """Controller names of a comma list (order kept, without repeats), each one of `known`."""
    names = list(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise ValueError(f"--controller {text!r}: expected a comma list of {', '.join(known)}")
    return names
