"""The one executor (in process and on local processes) and the one CSV cell format."""

import math
import os

import numpy as np
import pytest

from pymgran.run.tables import cell, read_rows, write_csv
from pymgran.study.executor import map_tasks, run_tasks


def square_or_fail(x):
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x, os.getpid(), os.environ.get("PYMGRAN_NO_PROGRESS")


@pytest.mark.parametrize("workers", [1, 2])
def test_map_tasks_keeps_the_order_and_reports_each(workers):
    seen = []
    out = map_tasks(square_or_fail, [3, 1, 2], workers=workers, each=lambda i, r: seen.append(i))
    assert [r[0] for r in out] == [9, 1, 4] and sorted(seen) == [0, 1, 2]
    pids = {r[1] for r in out}
    if workers == 1:
        assert pids == {os.getpid()}  # one worker: in this process
    else:
        assert os.getpid() not in pids and all(r[2] == "1" for r in out)  # worker processes, no bars


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failed_task_is_its_exception(workers):
    items = sorted(run_tasks(square_or_fail, [2, -1], workers=workers), key=lambda x: x[0])
    assert items[0][1][0] == 4 and items[0][2] is None
    assert items[1][1] is None and isinstance(items[1][2], ValueError)
    with pytest.raises(ValueError, match="negative -1"):
        map_tasks(square_or_fail, [2, -1], workers=workers)


def test_cells():
    assert cell(None) == "" and cell(True) == "true" and cell(np.bool_(False)) == "false"
    assert cell(0.1) == "0.1" and cell(np.float64(0.1)) == "0.1" and cell(np.int64(3)) == "3"
    assert cell(math.nan) == "nan" and cell(math.inf, nonfinite="") == ""
    assert cell("two\nlines  here") == "two lines here"


def test_write_csv_round_trip(tmp_path):
    p = write_csv(tmp_path / "t.csv", [{"a": 1.5, "b": "x,y"}, {"a": None}], ["a", "b"])
    assert read_rows(p) == [{"a": "1.5", "b": "x,y"}, {"a": "", "b": ""}]
    assert not (tmp_path / "t.csv.part").exists()


def test_sigterm_to_the_caller_stops_the_local_workers(tmp_path):
    """A SIGTERM to a script mapping tasks over local processes stops its workers with it (they
    went on, orphaned, when the parent simply died)."""
    import signal
    import subprocess
    import sys
    import time

    from test_sweep import _live_in_group, assert_group_gone, kill_group

    code = "import time\nfrom pymgran.study.executor import map_tasks\nmap_tasks(time.sleep, [120] * 4, workers=2)\n"
    err = tmp_path / "stderr"
    with open(err, "wb") as f:  # a file, not a pipe: orphaned workers would hold a pipe open
        proc = subprocess.Popen([sys.executable, "-c", code], stderr=f, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(_live_in_group(proc.pid)) < 3 and time.monotonic() < deadline:  # the caller + 2 workers
            time.sleep(0.05)
        assert len(_live_in_group(proc.pid)) >= 3 and proc.poll() is None, err.read_text()
        time.sleep(0.5)  # the workers have taken their tasks
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
        assert_group_gone(proc.pid, 10)
        assert "KeyboardInterrupt" in err.read_text()
    finally:
        kill_group(proc)
