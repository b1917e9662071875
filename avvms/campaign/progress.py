"""Campaign progress on stderr: a tqdm bar (runs done / total, failures, ETA) when stderr is a terminal, else one
plain line per finished run."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from avvms.campaign.worker import STATUS_OK


class Progress:
    """Counts finished runs out of `total` (`skipped` of them already done by an earlier campaign)."""

    def __init__(self, total: int, skipped: int = 0, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.total, self.done, self.failed = total, skipped, 0
        self._t0, self._new = time.monotonic(), 0
        self._bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=skipped, unit="run", file=self.stream, dynamic_ncols=True)
            self._bar.set_postfix(failed=0)

    def update(self, result: dict) -> None:
        """Count one finished run and show it."""
        self.done, self._new = self.done + 1, self._new + 1
        self.failed += result["status"] != STATUS_OK
        if self._bar is not None:
            self._bar.set_postfix(failed=self.failed, last=result["key"], refresh=False)
            self._bar.update(1)
            return
        elapsed = time.monotonic() - self._t0
        eta = elapsed / self._new * (self.total - self.done)
        reason = "" if result["status"] == STATUS_OK else f": {(result['reason'] or '').splitlines()[0][:120]}"
        print(f"campaign: {self.done}/{self.total} {result['key']} {result['status']}{reason} "
              f"({result['wall_s'] or 0:.0f} s wall; {self.failed} failed; ETA {eta:.0f} s)",
              file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
