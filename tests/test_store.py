"""A campaign's store: nothing lost and nothing mixed, across kills, edits and damage."""

from __future__ import annotations

import hashlib
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import PAPER, ROOT
from runtime.analyses import store
from runtime.errors import InputError

IDENTITY = {"config": {"robot": "x"}, "settings": {"draws": 40}, "version": "test"}
EXPECTED = [(k, "robust") for k in range(40)]
COLUMNS = ["draw", "variant", "value", "text"]


def _row(k: int) -> dict:
    return {"draw": k, "variant": "robust", "value": k / 7, "text": f"row {k}, with a comma"}


# A writer that commits rows one by one and says so after each commit.
WRITER = textwrap.dedent(f"""
    import sys
    sys.path.insert(0, {str(ROOT)!r})
    from runtime.analyses.store import Store
    identity, expected = {IDENTITY!r}, {EXPECTED!r}
    s = Store(__import__("pathlib").Path(sys.argv[1]), identity, expected, resume=True)
    print("ready", flush=True)
    for k in range(len(s.done()), 40):
        s.add({{"draw": k, "variant": "robust", "value": k / 7, "text": f"row {{k}}, with a comma"}})
        print(k, flush=True)
""")


def _kill_after(out: Path, committed: int, sig: int) -> None:
    """Start the writer, signal it once it has said it committed row ``committed``."""
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(out)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "ready\n"
    for line in proc.stdout:
        if int(line) >= committed:
            break
    proc.send_signal(sig)
    proc.communicate(timeout=60)


def _uninterrupted(out: Path) -> bytes:
    s = store.Store(out, IDENTITY, EXPECTED, resume=False)
    for k in range(40):
        s.add(_row(k))
    table = s.export_csv(out / "draws.csv", COLUMNS)
    s.close()
    return table.read_bytes()


def _check_interrupted_then_resumed(tmp_path: Path, committed: int, sig: int) -> None:
    out = tmp_path / f"run-{committed}-{sig}"
    out.mkdir()
    _kill_after(out, committed, sig)
    s = store.Store(out, IDENTITY, EXPECTED, resume=True)
    kept = s.rows()
    # Every row the writer said it committed is there, whole; nothing else but whole rows after it.
    assert len(kept) >= committed + 1 and kept == [_row(k) for k in range(len(kept))]
    for k in range(len(kept), 40):
        s.add(_row(k))
    resumed = s.export_csv(out / "draws.csv", COLUMNS).read_bytes()
    s.close()
    clean = tmp_path / f"clean-{committed}-{sig}"
    clean.mkdir()
    assert resumed == _uninterrupted(clean)


SIGNALS = st.sampled_from([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(committed=st.integers(0, 38), sig=SIGNALS)
def test_two_hundred_random_interruptions_resume_to_the_uninterrupted_table(tmp_path, committed, sig):
    """SIGINT, SIGTERM or kill -9 at a random row of a writer that commits row by row: every row it
    said it committed is there whole, and the resumed table is the uninterrupted one, byte for byte."""
    _check_interrupted_then_resumed(tmp_path, committed, sig)


def test_resume_refuses_an_edited_config_and_names_what_changed(tmp_path):
    edited = tmp_path / "edited.toml"
    edited.write_text(PAPER.read_text().replace("K1 = 8.0", "K1 = 9.0"))
    assert edited.read_text() != PAPER.read_text()
    before = {"config": store.config_content(PAPER), "settings": {}, "version": "v"}
    after = {"config": store.config_content(edited), "settings": {}, "version": "v"}
    store.Store(tmp_path, before, EXPECTED, resume=False).close()
    with pytest.raises(InputError, match=r"holds another campaign: config.control.K1 was 8.0, is 9.0"):
        store.Store(tmp_path, after, EXPECTED, resume=True)


def test_the_same_content_by_another_path_or_with_other_comments_is_the_same_campaign(tmp_path, monkeypatch):
    commented = tmp_path / "commented.toml"
    commented.write_text("# a note of mine\n" + PAPER.read_text().replace("K1 = 8.0", "K1 = 8.0   # tried 9"))
    monkeypatch.chdir(PAPER.parent)
    ids = [{"config": store.config_content(p), "settings": {}, "version": "v"}
           for p in (PAPER, Path(PAPER.name), commented)]
    store.Store(tmp_path, ids[0], EXPECTED, resume=False).close()
    for identity in ids[1:]:
        store.Store(tmp_path, identity, EXPECTED, resume=True).close()


def test_a_package_version_or_a_setting_of_its_own_is_another_campaign(tmp_path):
    store.Store(tmp_path, IDENTITY, EXPECTED, resume=False).close()
    with pytest.raises(InputError, match=r"version was 'test', is 'other'"):
        store.Store(tmp_path, {**IDENTITY, "version": "other"}, EXPECTED, resume=True)
    with pytest.raises(InputError, match=r"settings.draws was 40, is 41"):
        store.Store(tmp_path, {**IDENTITY, "settings": {"draws": 41}}, EXPECTED, resume=True)


def test_rows_outside_the_campaign_and_a_row_twice_are_refused(tmp_path):
    s = store.Store(tmp_path, IDENTITY, EXPECTED, resume=False)
    s.add(_row(39))
    with pytest.raises(ValueError, match=r"draw \(40, 'robust'\) is not one of this campaign's"):
        s.add(_row(40))
    with pytest.raises(Exception, match="UNIQUE"):
        s.add(_row(39))
    s.close()
    with pytest.raises(InputError, match=r"holds rows this campaign cannot have: 39/robust"):
        store.Store(tmp_path, IDENTITY, EXPECTED[:10], resume=True)


def test_an_existing_campaign_needs_resume_and_a_bare_draws_csv_is_refused(tmp_path):
    campaign = tmp_path / "a"
    campaign.mkdir()
    store.Store(campaign, IDENTITY, EXPECTED, resume=False).close()
    with pytest.raises(InputError, match=r"holds a campaign \(draws.sqlite\): pass --resume"):
        store.Store(campaign, IDENTITY, EXPECTED, resume=False)
    bare = tmp_path / "b"
    bare.mkdir()
    (bare / "draws.csv").write_text("")  # a kill before the first row, by an older version
    with pytest.raises(InputError, match=r"draws.csv exists: pass --resume"):
        store.Store(bare, IDENTITY, EXPECTED, resume=False)
    with pytest.raises(InputError, match=r"holds a draws.csv without its draws.sqlite"):
        store.Store(bare, IDENTITY, EXPECTED, resume=True)


@pytest.mark.parametrize("damage", [b"not a database at all" * 100, b""])
def test_a_damaged_store_is_one_line(tmp_path, damage):
    s = store.Store(tmp_path, IDENTITY, EXPECTED, resume=False)
    s.add(_row(0))
    s.close()
    path = tmp_path / store.NAME
    path.write_bytes(damage + path.read_bytes()[len(damage):] if damage else b"")
    (tmp_path / f"{store.NAME}-wal").unlink(missing_ok=True)
    if damage:
        with pytest.raises(InputError, match=r"draws.sqlite is damaged .*: use a new --out"):
            store.Store(tmp_path, IDENTITY, EXPECTED, resume=True)
    else:  # emptied: it holds nothing, and starts again under its identity
        assert store.Store(tmp_path, IDENTITY, EXPECTED, resume=True).rows() == []


def test_a_campaign_knows_its_model_file_by_content(tmp_path):
    """An edited model file is another campaign (a resume is refused); a moved one is the same."""
    (tmp_path / "identified.toml").write_text("[model]\nk1 = 1.0\n")
    config = tmp_path / "task.toml"
    config.write_text('model = "identified.toml"\n')
    before = store.config_content(config)
    assert before["model"] == {"sha256": hashlib.sha256(b"[model]\nk1 = 1.0\n").hexdigest()}
    (tmp_path / "identified.toml").write_text("[model]\nk1 = 2.0\n")
    assert store.config_content(config) != before
