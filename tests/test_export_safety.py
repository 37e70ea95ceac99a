"""Exports and saves that survive SIGKILL and concurrent writers, files whose sizes are checked
before anything is allocated, and signed exports (HMAC-SHA256)."""

from __future__ import annotations

import hashlib
import hmac
import json
import multiprocessing
import os
import random
import signal
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.files import atomic as atomic_files
from sb3_hfql.files import bounded_npz
from sb3_hfql.files import export as serialization
from sb3_hfql.files.export import MAX_JSON_BYTES, MAX_JSON_DEPTH
from tests.crafting import export_arrays, resign

FORK = multiprocessing.get_context("fork")


@pytest.fixture(scope="module")
def pair():
    """Two models of the same settings that differ in every q (told apart after a load)."""
    return (
        HFQL("MountainCarContinuous-v0", grid=40, q_init=1.0, seed=0),
        HFQL("MountainCarContinuous-v0", grid=40, q_init=2.0, seed=0),
    )


def _which(model, pair) -> int:
    q = model.policy.q.numpy()
    for k, candidate in enumerate(pair):
        if np.array_equal(q, candidate.policy.q.numpy()):
            return k
    raise AssertionError("the loaded model is neither of the two written")


def _temporaries(folder: Path) -> list[str]:
    return sorted(name for name in os.listdir(folder) if name.endswith(".tmp"))


# -- SIGKILL during export and save ------------------------------------------------------------------
def _write_forever(pair, path, kind, ready):
    """Child process: write the two models in turn, for ever."""
    k = 0
    while True:
        model = pair[k % 2]
        model.export(path) if kind == "export" else model.save(path)
        k += 1
        if k == 2:
            ready.set()


@pytest.mark.parametrize("kind", ["export", "save"])
def test_sigkill_leaves_a_loadable_file_and_no_temporaries(pair, tmp_path, kind):
    path = tmp_path / ("model" if kind == "export" else "model.zip")
    load = HFQL.from_export if kind == "export" else HFQL.load
    started = time.perf_counter()
    pair[0].export(tmp_path / "timing") if kind == "export" else pair[0].save(tmp_path / "timing.zip")
    duration = time.perf_counter() - started  # schedules the kills; nothing is asserted on it
    rng = random.Random(13)
    outcomes = []
    killed_mid_write = 0
    for _ in range(20):
        ready = FORK.Event()
        child = FORK.Process(target=_write_forever, args=(pair, path, kind, ready), daemon=True)
        child.start()
        assert ready.wait(120), "the writer never finished a write"
        time.sleep(rng.uniform(0.0, 2.0 * duration))
        os.kill(child.pid, signal.SIGKILL)
        child.join()
        killed_mid_write += bool(_temporaries(tmp_path))
        outcomes.append(_which(load(path), pair))  # the previous file or the new one, whole
    assert set(outcomes) <= {0, 1}
    assert killed_mid_write > 0  # the kills did land while a file was being written
    pair[1].export(path) if kind == "export" else pair[1].save(path)  # the next write cleans up
    assert _temporaries(tmp_path) == []
    assert _which(load(path), pair) == 1


def test_killed_between_the_two_renames_is_finished(pair, tmp_path):
    """An exporter killed after its NPZ rename and before its JSON's: readers load the new export
    from the finished temporary, and the next save or export in the folder renames it into place."""
    path = tmp_path / "model"
    pair[0].export(path)

    def export_and_die():
        real_replace = os.replace

        def replace(source, target):
            real_replace(source, target)
            if str(target).endswith(".npz"):
                os.kill(os.getpid(), signal.SIGKILL)

        os.replace = replace
        pair[1].export(path)

    child = FORK.Process(target=export_and_die, daemon=True)
    child.start()
    child.join()
    assert child.exitcode == -signal.SIGKILL
    assert len(_temporaries(tmp_path)) == 1
    assert _which(HFQL.from_export(path), pair) == 1  # the reader finds the finished JSON
    pair[0].save(tmp_path / "other.zip")  # any save in the folder completes the export
    assert _temporaries(tmp_path) == []
    assert json.loads((tmp_path / "model.json").read_text())["export_id"] == _npz_id(tmp_path / "model.npz")
    assert _which(HFQL.from_export(path), pair) == 1


def _npz_id(npz_path: Path) -> str:
    with np.load(npz_path) as data:
        return bytes(data["export_id"]).hex()


def test_interrupted_export_keeps_the_previous_pair(pair, tmp_path, monkeypatch):
    path = tmp_path / "model"
    pair[0].export(path)

    def broken_savez(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(serialization.np, "savez", broken_savez)
    with pytest.raises(OSError, match="No space left"):
        pair[1].export(path)
    monkeypatch.undo()
    assert sorted(os.listdir(tmp_path)) == ["model.json", "model.npz"]
    assert _which(HFQL.from_export(path), pair) == 0


# -- concurrent exporters and a reader ---------------------------------------------------------------
def _export_until(model, path, stop):
    while not stop.is_set():
        model.export(path)


def test_concurrent_exporters_and_a_reader(pair, tmp_path):
    path = tmp_path / "shared"
    pair[0].export(path)
    stop = FORK.Event()
    writers = [FORK.Process(target=_export_until, args=(m, path, stop), daemon=True) for m in pair]
    for writer in writers:
        writer.start()
    seen, failures = [], []
    try:
        for _ in range(150):
            try:
                seen.append(_which(HFQL.from_export(path), pair))
            except ValueError as error:
                failures.append(str(error))
    finally:
        stop.set()
        for writer in writers:
            writer.join(60)
    assert failures == []
    assert set(seen) <= {0, 1}
    json_id = json.loads((tmp_path / "shared.json").read_text())["export_id"]
    assert json_id == _npz_id(tmp_path / "shared.npz")  # a consistent pair at rest
    HFQL.from_export(path)
    assert _temporaries(tmp_path) == []


def test_a_reader_retries_then_says_the_export_changed(pair, tmp_path, monkeypatch):
    pair[0].export(tmp_path / "a")
    pair[1].export(tmp_path / "b")
    os.replace(tmp_path / "b.npz", tmp_path / "a.npz")  # a mixed pair, as a racing writer leaves it
    sleeps = []
    monkeypatch.setattr(serialization.time, "sleep", sleeps.append)
    with pytest.raises(
        ValueError, match=r"belong to different exports .*the export changed while it was read"
    ):
        HFQL.from_export(tmp_path / "a")
    assert len(sleeps) == serialization.READ_ATTEMPTS - 1


def test_without_fcntl_exports_and_reads_still_work(pair, tmp_path, monkeypatch):
    monkeypatch.setattr(atomic_files, "fcntl", None)
    pair[1].export(tmp_path / "m")
    assert _which(HFQL.from_export(tmp_path / "m"), pair) == 1


def test_stale_temporaries_are_removed_live_ones_kept(pair, tmp_path):
    """Whether a writer runs is its lock on the temporary, not its process id: an unlocked file
    (even one named with this live process's id) is a dead writer's, a locked one (even one named
    with a dead id, as a writer in another PID namespace writes it) is live."""
    import fcntl

    dead = FORK.Process(target=os._exit, args=(0,))
    dead.start()
    dead.join()
    stale = tmp_path / f".model.zip.{os.getpid()}.0123456789abcdef.tmp"
    live = tmp_path / f".model.zip.{dead.pid}.0123456789abcdef.tmp"
    other = tmp_path / ".notes.tmp"
    for file in (stale, live, other):
        file.write_bytes(b"partial")
    with open(live, "rb") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        pair[0].save(tmp_path / "model.zip")
        assert not stale.exists() and live.exists() and other.exists()


# -- sizes checked before anything is allocated --------------------------------------------------------
@pytest.fixture()
def exported(pair, tmp_path):
    return pair[0].export(tmp_path / "m")


def _document(json_path):
    return json.loads(json_path.read_text())


def _resign_document(json_path, document):
    document.pop("checksum", None)
    document["checksum"] = hashlib.sha256(serialization._canonical(document)).hexdigest()
    json_path.write_text(json.dumps(document))


def test_json_size_is_capped_before_parsing(exported, monkeypatch):
    json_path, _ = exported
    with open(json_path, "ab") as file:
        file.write(b" " * MAX_JSON_BYTES)

    def no_parsing(*args, **kwargs):
        raise AssertionError("parsed")

    monkeypatch.setattr(serialization.json, "loads", no_parsing)
    with pytest.raises(ValueError, match=r"m\.json is larger than 16,777,216 bytes"):
        HFQL.from_export(json_path)


@pytest.mark.parametrize(
    "hyperparameters,message",
    [
        ({"max_rules": 10**7, "grid": [2, 2]}, r"the rule base would need .* above the limit of 2\.0 GiB"),
        ({"grid": [100000, 100000]}, r"the rule base would need .* above the limit"),
        ({"action_centres": 10**6}, r"would need .* above the limit"),
        ({"gamma": 1.5}, r"gamma must be in \[0, 1\), got 1\.5"),
        ({"grid": [2.5, 2]}, r"grid\[0\] must be a whole number >= 2, got 2\.5 \(float\)"),
    ],
    ids=["max-rules-1e7", "grid-1e5", "action-centres-1e6", "gamma", "grid-float"],
)
def test_hyperparameters_are_checked_before_arrays_are_read(exported, monkeypatch, hyperparameters, message):
    json_path, _ = exported
    document = _document(json_path)
    document["hyperparameters"].update(hyperparameters)
    _resign_document(json_path, document)

    def no_reading(*args, **kwargs):
        raise AssertionError("arrays read")

    monkeypatch.setattr(bounded_npz, "read_members", no_reading)
    with pytest.raises(ValueError, match=message):
        HFQL.from_export(json_path)


def test_manifest_shapes_are_checked_before_arrays_are_read(exported, monkeypatch):
    json_path, _ = exported
    document = _document(json_path)
    document["arrays"]["q"]["shape"] = [10**6, 10**6]
    _resign_document(json_path, document)
    monkeypatch.setattr(bounded_npz, "read_members", lambda *a, **k: pytest.fail("arrays read"))
    with pytest.raises(ValueError, match=r"array 'q' has shape \[1000000, 1000000\] in the manifest"):
        HFQL.from_export(json_path)


def _replace_member(npz_path: Path, member: str, content: bytes, compress: bool = False) -> None:
    with zipfile.ZipFile(npz_path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members[member] = content
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(npz_path, "w", method) as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def _npy_header(shape, descr="<f8") -> bytes:
    header = repr({"descr": descr, "fortran_order": False, "shape": tuple(shape)}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header


def test_npy_header_of_1e12_elements_is_a_value_error(exported):
    _, npz_path = exported
    q_shape = np.load(npz_path)["q"].shape
    data = np.zeros(q_shape).tobytes()
    _replace_member(npz_path, "q.npy", _npy_header((10**6, 10**6)) + data)
    with pytest.raises(
        ValueError, match=r"array 'q''s header declares shape \[1000000, 1000000\] of float64"
    ):
        HFQL.from_export(npz_path)


def test_inflating_member_is_refused_before_decompressing(exported, monkeypatch):
    _, npz_path = exported
    q_shape = np.load(npz_path)["q"].shape
    bomb = _npy_header(q_shape) + bytes(64 * 1024**2)  # 64 MiB of zeros deflate to ~64 KiB
    _replace_member(npz_path, "q.npy", bomb, compress=True)
    assert npz_path.stat().st_size < 2 * 1024**2
    real_open = zipfile.ZipFile.open

    def open_but_not_q(self, name, *args, **kwargs):
        assert getattr(name, "filename", name) != "q.npy", "q.npy decompressed"
        return real_open(self, name, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", open_but_not_q)
    with pytest.raises(
        ValueError, match=rf"array 'q' declares {len(bomb):,} bytes uncompressed; shape \[1600, 3\]"
    ):
        HFQL.from_export(npz_path)


N_Q = 1600 * 3 * 8  # bytes of q in the exported fixture


@pytest.mark.parametrize(
    "content,message",
    [
        (_npy_header((1600, 3), "|O") + bytes(N_Q), r"header declares shape \[1600, 3\] of object"),
        (_npy_header((1600, 3), ">f8") + bytes(N_Q), r"header declares shape \[1600, 3\] of >f8"),
        (_npy_header((1600, 3)) + bytes(N_Q - 1), r"holds 38,399 data bytes, not 38,400"),
        (_npy_header((1600, 3)) + bytes(N_Q + 1), r"holds 38,401 data bytes, not 38,400"),
        (b"\x93NUMPY\x09\x00" + bytes(N_Q + 100), r"format version \(9, 0\), not 1\.0 or 2\.0"),
        (b"\x93NUMPY\x01\x00\x10\x00{'descr': (((((((" + bytes(N_Q + 100), r"unreadable \.npy header"),
        (b"not an npy file" + bytes(N_Q), r"unreadable \.npy header"),
    ],
    ids=[
        "object-dtype",
        "big-endian",
        "short-data",
        "long-data",
        "npy-version-9",
        "garbage-header",
        "no-magic",
    ],
)
def test_bad_npy_members(exported, content, message):
    _, npz_path = exported
    assert np.load(npz_path)["q"].shape == (1600, 3)
    _replace_member(npz_path, "q.npy", content)
    with pytest.raises(ValueError, match=message):
        HFQL.from_export(npz_path)


@pytest.mark.parametrize("extra", [2000, 66_000], ids=["zip", "zip64-end-record"])
def test_zip_directory_of_many_entries_is_refused(exported, extra):
    _, npz_path = exported
    with zipfile.ZipFile(npz_path, "a") as archive:
        for k in range(extra):
            archive.writestr(f"junk{k}", b"")
    with pytest.raises(ValueError, match=rf"its zip directory lists {extra // 1000},0\d\d entries"):
        HFQL.from_export(npz_path)


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 200_000], ids=["deeper-than-the-limit", "recursion"])
def test_deep_json_is_a_value_error(exported, depth):
    json_path, _ = exported
    text = json_path.read_text()
    json_path.write_text(text.replace('"notes": []', '"notes": ' + "[" * depth + "]" * depth))
    with pytest.raises(ValueError, match=r"nests (deeper than 32 levels|too deeply)"):
        HFQL.from_export(json_path)


def test_huge_integer_in_json_is_a_value_error(exported):
    json_path, _ = exported
    text = json_path.read_text()
    json_path.write_text(text.replace('"num_timesteps": 0', '"num_timesteps": ' + "9" * 5000))
    with pytest.raises(ValueError, match=r"m\.json is not valid JSON"):
        HFQL.from_export(json_path)


def test_special_files_are_refused(exported, tmp_path):
    json_path, _ = exported
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=r"fifo\.json is not a regular file"):
        HFQL.from_export(fifo)
    zero = tmp_path / "zero.json"
    zero.symlink_to("/dev/zero")
    with pytest.raises(ValueError, match=r"zero\.json is not a regular file"):
        HFQL.from_export(zero)
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(ValueError, match=r"folder\.json is a folder"):
        HFQL.from_export(tmp_path / "folder.json")


def test_version_1_exports_still_load(pair, tmp_path):
    """Exports written before the export id (format 1) load as they did."""
    json_path, npz_path = pair[1].export(tmp_path / "old")
    document = _document(json_path)
    document["format_version"] = 1
    document.pop("export_id")
    resign(json_path, npz_path, export_arrays(npz_path), document=document)
    assert _which(HFQL.from_export(json_path), pair) == 1


# -- signed exports ---------------------------------------------------------------------------------------
KEY = b"a secret shared by who exports and who loads"


def test_signed_export_round_trip(pair, tmp_path, monkeypatch):
    json_path, _ = pair[1].export(tmp_path / "signed", key=KEY)
    assert _document(json_path)["signature"]["algorithm"] == "HMAC-SHA256"
    compared = []
    real = hmac.compare_digest
    monkeypatch.setattr(serialization.hmac, "compare_digest", lambda a, b: compared.append(1) or real(a, b))
    assert _which(HFQL.from_export(json_path, key=KEY), pair) == 1
    assert _which(HFQL.from_export(json_path, key=KEY.decode()), pair) == 1  # text keys are UTF-8
    assert compared == [1, 1]
    assert _which(HFQL.from_export(json_path), pair) == 1  # without a key the signature is not needed


def test_tampered_but_resigned_export_is_refused_with_a_key(pair, tmp_path):
    json_path, npz_path = pair[1].export(tmp_path / "signed", key=KEY)
    signature = _document(json_path)["signature"]
    arrays = export_arrays(npz_path)
    arrays["q"][0, 0] = 1e6  # a valid rule base, a changed policy: manifest and checksum recomputed
    resign(json_path, npz_path, arrays)
    document = _document(json_path)
    document["signature"] = signature  # whoever edited it cannot recompute the HMAC without the key
    _resign_document(json_path, document)
    assert HFQL.from_export(json_path).policy.q[0, 0] == 1e6  # the checksum detects accidents only
    with pytest.raises(ValueError, match=r"signed\.json: the signature does not match"):
        HFQL.from_export(json_path, key=KEY)


def test_missing_or_foreign_signature_is_refused_with_a_key(pair, tmp_path):
    json_path, _ = pair[1].export(tmp_path / "plain")
    with pytest.raises(ValueError, match=r"plain\.json is not signed, but a key was given"):
        HFQL.from_export(json_path, key=KEY)
    signed, _ = pair[1].export(tmp_path / "signed", key=b"another key")
    with pytest.raises(ValueError, match="the signature does not match"):
        HFQL.from_export(signed, key=KEY)
    document = _document(signed)
    document["signature"]["algorithm"] = "MD5"
    _resign_document(signed, document)
    with pytest.raises(ValueError, match=r"signed with 'MD5'; this sb3-hfql checks 'HMAC-SHA256'"):
        HFQL.from_export(signed, key=b"another key")


@pytest.mark.parametrize("key,message", [(b"", "key is empty"), (42, "key must be bytes or str, got int")])
def test_bad_keys(pair, tmp_path, key, message):
    with pytest.raises(ValueError, match=message):
        pair[0].export(tmp_path / "m", key=key)
    assert not (tmp_path / "m.json").exists()


def test_cli_signs_and_verifies_with_a_key_file(pair, tmp_path, capsys):
    from sb3_hfql.cli import main

    pair[1].save(tmp_path / "model.zip")
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY + b"\n")  # surrounding whitespace is not part of the key
    assert (
        main(["export", str(tmp_path / "model.zip"), str(tmp_path / "out"), "--key-file", str(key_file)]) == 0
    )
    assert _which(HFQL.from_export(tmp_path / "out", key=KEY), pair) == 1
    assert main(["rules", str(tmp_path / "out.json"), "--key-file", str(key_file), "--top", "1"]) == 0
    key_file.write_bytes(b"another key")
    capsys.readouterr()
    assert main(["rules", str(tmp_path / "out.json"), "--key-file", str(key_file)]) == 2
    assert "the signature does not match" in capsys.readouterr().err
