"""Live bars on stderr while a study is prepared and while it runs."""

from __future__ import annotations

from typing import Callable, Optional

#: Studies of fewer runs than this are listed and read without a bar (it would only flash).
PREPARE_BAR_FROM = 2_000
#: Runs listed (or rows read) between two reports of the preparation.
REPORT_EVERY = 1_000


class PrepareBar:
    """A bar on stderr while a large study is listed and its finished rows are read
    (gone once it runs); nothing when ``on`` is false.  Use as a context manager."""

    def __init__(self, on: bool):
        self.on, self.bar = on, None

    def __enter__(self) -> "PrepareBar":
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()

    def step(self, what: str) -> Optional[Callable[[int, int], None]]:
        """A ``(done, total)`` callback drawing ``what`` (None when off)."""
        if not self.on:
            return None
        task = []

        def update(done: int, total: int) -> None:
            if total < PREPARE_BAR_FROM:
                return
            if self.bar is None:
                from rich.console import Console
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

                self.bar = Progress(TextColumn("{task.description}"), MofNCompleteColumn(), BarColumn(),
                                    TimeElapsedColumn(), console=Console(stderr=True), transient=True)
                self.bar.start()
            if not task:
                task.append(self.bar.add_task(what, total=total))
            self.bar.update(task[0], completed=done)

        return update


class RunsBar:
    """Live bar on stderr: runs done of those to run, failures, time left."""

    def __init__(self, total: int, resumed: int):
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.bar = Progress(TextColumn("runs"), MofNCompleteColumn(), BarColumn(), TextColumn("{task.fields[info]}"),
                            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                            console=Console(stderr=True))
        self.resumed = resumed
        self.task = self.bar.add_task("study", total=total, info=self._info(0))
        self.bar.start()

    def _info(self, failed: int) -> str:
        said = [f"{failed} failed"]
        if self.resumed:
            said.append(f"{self.resumed} resumed")
        return ", ".join(said)

    def update(self, s: dict) -> None:
        self.bar.update(self.task, completed=s["done"], info=self._info(s["failed"]))

    def stop(self) -> None:
        self.bar.stop()

