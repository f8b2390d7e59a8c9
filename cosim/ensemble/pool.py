"""FMU instances kept between the runs of one worker process.

Unpacking and instantiating the six FMUs of a scenario costs about a second (pythonfmu
imports each slave's module and builds its model); an ensemble runs hundreds of cases per
worker, so each worker keeps one instance per (component, FMU file) and hands it to the
master again after fmi2Terminate + fmi2Reset. pythonfmu's fmi2Reset builds the slave
object anew, so every value returns to its start value and a reused instance runs bit for
bit like a fresh one (tests/cosim/ensemble/test_pool.py checks it on a case with changed
parameters followed by the nominal one). An instance whose run failed is freed, never
reused: the next case gets a fresh one.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from fmpy import extract

from ..slave import Slave, open_slave


class InstancePool:
    """`acquire`/`release` for `cosim.master.simulate(..., instances=pool)`."""

    def __init__(self, reuse: bool = True, work_dir: str | Path | None = None) -> None:
        self.reuse = reuse
        self._work = Path(tempfile.mkdtemp(prefix="supercav-pool-", dir=work_dir))
        self._unzipped: dict[str, Path] = {}
        self._idle: dict[tuple[str, str], Slave] = {}
        self.instantiated = 0
        """Fresh instances made so far (a measure of the reuse)."""
        self.reused = 0

    @staticmethod
    def _key(name: str, fmu_path: str | Path) -> tuple[str, str]:
        return name, str(Path(fmu_path).resolve())

    def _unzip(self, fmu_path: str | Path) -> Path:
        path = str(Path(fmu_path).resolve())
        folder = self._unzipped.get(path)
        if folder is None:
            folder = self._work / f"{len(self._unzipped)}-{Path(path).stem}"
            extract(path, unzipdir=str(folder))
            self._unzipped[path] = folder
        return folder

    def acquire(self, name: str, fmu_path: str | Path) -> Slave:
        slave = self._idle.pop(self._key(name, fmu_path), None)
        if slave is not None:
            self.reused += 1
            return slave
        slave = open_slave(fmu_path, instance_name=name, unzip_dir=self._unzip(fmu_path))
        self.instantiated += 1
        return slave

    def release(self, name: str, slave: Slave, reusable: bool) -> None:
        key = self._key(name, slave.path)
        if reusable and self.reuse and key not in self._idle:
            try:
                slave.fmu.terminate()
                slave.fmu.reset()
            except Exception:  # an instance that refuses a reset is not reused
                slave.free(terminate=False)
                return
            slave.messages.clear()
            self._idle[key] = slave
            return
        slave.free()

    def close(self) -> None:
        """Free every idle instance and remove the unpacked FMUs."""
        for slave in self._idle.values():
            try:
                slave.free(terminate=False)
            except Exception:
                pass
        self._idle.clear()
        shutil.rmtree(self._work, ignore_errors=True)

    def __enter__(self) -> InstancePool:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
