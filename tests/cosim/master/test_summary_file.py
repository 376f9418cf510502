"""summary.json (output.write_summary): replaced whole, on the disk before the rename when durable."""
import json
import os

import pytest

from flexlambda.cosim.master import output
from flexlambda.cosim.master.output import SUMMARY_NAME, write_summary


@pytest.mark.parametrize("durable", [True, False])
def test_the_summary_is_replaced_whole_and_synced_only_when_durable(tmp_path, monkeypatch, durable):
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(output.os, "fsync", lambda fd: synced.append(fd) or real_fsync(fd))
    write_summary(tmp_path, {"status": "running"}, durable=False)
    write_summary(tmp_path, {"status": "done", "rows": 3}, durable=durable)
    assert json.loads((tmp_path / SUMMARY_NAME).read_text()) == {"status": "done", "rows": 3}
    assert sorted(p.name for p in tmp_path.iterdir()) == [SUMMARY_NAME]  # no temporary file left
    assert len(synced) == (1 if durable else 0)
