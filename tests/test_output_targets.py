"""Output paths that are not plain files (issue 24, defects 2 and 8, and the output-path parts
of 11): a FIFO, the null device or a terminal is written through and stays what it is; a
socket, a directory, a loop of symbolic links, a name too long or an empty path is refused in
one line with exit 2 before any work; the folder lock is never taken through a link, a hard link
or a device. No test here touches the real ``/dev/null``: a private null device node is made in
a temporary folder where the process may (root), else that case is skipped."""

import os
import socket
import stat
import threading

import pytest

from boomdyn import cli
from boomdyn.base import io
from boomdyn.base.errors import ConfigError

GUSTS = ["gusts", "--level", "light", "--seed", "1", "--duration-s", "2", "--dt-s", "0.1"]


def _main(argv, capsys):
    """(exit status, stderr lines) of ``boomdyn argv`` run in-process."""
    rc = cli.main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return rc, err


def _refused(argv, capsys, *words):
    rc, err = _main(argv, capsys)
    assert rc == 2, err
    assert len(err) == 1 and "Traceback" not in err[0], err
    for w in words:
        assert w in err[0], err
    return err[0]


def _reader(path, got: list):
    """A thread that reads FIFO ``path`` to its end into ``got``."""

    def read():
        with open(path, "rb") as fh:
            got.append(fh.read())

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


def test_a_fifo_as_gusts_out_receives_the_csv_and_stays_a_fifo(tmp_path, capsys):
    fifo = tmp_path / "g.csv"
    os.mkfifo(fifo)
    got: list = []
    t = _reader(fifo, got)
    rc, err = _main([*GUSTS, "--out", str(fifo)], capsys)
    t.join(20)
    assert rc == 0, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    text = got[0].decode()
    assert text.startswith("t_s,u_m_s,v_m_s,w_m_s\n") and len(text.splitlines()) == 22
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.csv"]  # no temporary left


def test_a_link_to_a_fifo_is_written_through_and_both_stay(tmp_path, capsys):
    fifo, link = tmp_path / "pipe", tmp_path / "link.csv"
    os.mkfifo(fifo)
    link.symlink_to(fifo)
    got: list = []
    t = _reader(fifo, got)
    rc, err = _main([*GUSTS, "--out", str(link)], capsys)
    t.join(20)
    assert rc == 0, err
    assert link.is_symlink() and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert got[0].startswith(b"t_s,")


def _private_null(tmp_path):
    dev = tmp_path / "null"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.stat(os.devnull).st_rdev)
    except (PermissionError, OSError):
        pytest.skip("cannot make a device node here (not root)")
    return dev


def test_a_null_device_as_out_is_a_sink_and_stays_a_device(tmp_path, capsys):
    dev = _private_null(tmp_path)
    rc, err = _main([*GUSTS, "--out", str(dev)], capsys)
    assert rc == 0, err
    st = os.lstat(dev)
    assert stat.S_ISCHR(st.st_mode) and st.st_rdev == os.stat(os.devnull).st_rdev


def test_linearize_npz_into_a_fifo_stays_a_fifo(tmp_path, capsys):
    fifo = tmp_path / "lin.npz"
    os.mkfifo(fifo)
    got: list = []
    t = _reader(fifo, got)
    rc, err = _main(["linearize", "--npz", str(fifo)], capsys)
    t.join(60)
    assert rc == 0, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert got[0][:2] == b"PK"  # a zip archive (numpy's .npz) came through


def test_non_regular_targets_are_refused_in_one_line_and_left_alone(tmp_path, capsys):
    sock = tmp_path / "s.csv"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    try:
        _refused([*GUSTS, "--out", str(sock)], capsys, "--out", "socket")
        assert stat.S_ISSOCK(os.lstat(sock).st_mode)
        _refused(["linearize", "--npz", str(sock)], capsys, "--npz", "socket")
        _refused(["linearize", "--bode", str(sock)], capsys, "--bode", "socket")
        assert stat.S_ISSOCK(os.lstat(sock).st_mode)
    finally:
        s.close()
    _refused([*GUSTS, "--out", str(tmp_path)], capsys, "--out", "directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


def test_link_loops_long_names_and_empty_paths_are_refused_up_front(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    _refused([*GUSTS, "--out", str(a)], capsys, "--out", "symbolic links")
    _refused([*GUSTS, "--out", str(a / "x.csv")], capsys, "--out")
    _refused(["run", "fig5b", "--no-plots", "--out", str(a)], capsys, "--out")
    _refused(["run", "fig5b", "--no-plots", "--out", str(a / "sub")], capsys, "--out")
    _refused([*GUSTS, "--out", str(tmp_path / ("n" * 300 + ".csv"))], capsys, "--out", "bytes")
    _refused(["run", "fig5b", "--no-plots", "--out", str(tmp_path / ("d" * 300))], capsys)
    _refused([*GUSTS, "--out", ""], capsys, "--out", "empty")
    dangling = tmp_path / "gone"
    dangling.symlink_to(tmp_path / "nowhere")
    _refused(["run", "fig5b", "--no-plots", "--out", str(dangling)], capsys, "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "gone"]


def test_a_legal_name_near_the_limit_is_written(tmp_path, capsys):
    """A name of 250 bytes is legal; the temporary beside it must not make it fail after the
    work (its name carries a digest of a long target's name instead of the name)."""
    out = tmp_path / ("g" * 246 + ".csv")
    rc, err = _main([*GUSTS, "--out", str(out)], capsys)
    assert rc == 0, err
    assert out.is_file() and [p.name for p in tmp_path.iterdir()] == [out.name]


def test_stale_temporaries_of_a_long_name_are_recognised(tmp_path):
    """The next writer removes a killed writer's temporary of a long owned name too."""
    name = "r" * 240 + ".csv"
    tmp = tmp_path / (io.TMP_PREFIX + "abcdefgh" + io._tmp_suffix(name))
    assert len(tmp.name.encode()) <= 255
    tmp.write_text("torn")
    (tmp_path / io.MANIFEST_NAME).write_text(io.json_text(dict(files=[name], folders=[])))
    removed = io.remove_owned(str(tmp_path))
    assert str(tmp) in removed and not tmp.exists()


def test_the_lock_is_never_taken_through_a_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / io.LOCK_NAME).symlink_to(victim)
    with pytest.raises(ConfigError, match="symbolic link"):
        with io.OutputFolder(out, "boomdyn run", "t"):
            pass
    assert victim.read_text() == "precious\n"
    (out / io.LOCK_NAME).unlink()
    os.link(victim, out / io.LOCK_NAME)  # a hard link: the same file as the victim
    with pytest.raises(ConfigError, match="lock"):
        with io.OutputFolder(out, "boomdyn run", "t"):
            pass
    assert victim.read_text() == "precious\n"
    (out / io.LOCK_NAME).unlink()
    os.mkfifo(out / io.LOCK_NAME)
    with pytest.raises(ConfigError, match="not a regular file"):
        with io.OutputFolder(out, "boomdyn run", "t"):
            pass
    assert stat.S_ISFIFO(os.lstat(out / io.LOCK_NAME).st_mode)


def test_a_symlinked_lock_refuses_the_command_in_one_line(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / io.LOCK_NAME).symlink_to(victim)
    _refused(["run", "fig5b", "--no-plots", "--out", str(out)], capsys, "--out", "symbolic link")
    assert victim.read_text() == "precious\n"
    assert sorted(p.name for p in out.iterdir()) == [io.LOCK_NAME]


def test_a_fifo_in_place_of_the_manifest_neither_blocks_nor_is_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / io.MANIFEST_NAME)
    assert io.read_manifest(str(out)) == {}  # not opened: a FIFO with no writer would block
    with pytest.raises(ConfigError, match="FIFO"):
        with io.OutputFolder(out, "boomdyn run", "t"):
            pass
    assert stat.S_ISFIFO(os.lstat(out / io.MANIFEST_NAME).st_mode)


def test_target_kind_classifies(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    assert io.target_kind(f) == "file"
    assert io.target_kind(tmp_path / "new") == "new"
    os.mkfifo(tmp_path / "p")
    assert io.target_kind(tmp_path / "p") == "sink"
    with pytest.raises(IsADirectoryError):
        io.target_kind(tmp_path)
    with pytest.raises(ConfigError, match="--x"):
        io.target_kind(tmp_path, "--x")


def _tiny_scenario(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "s"\ntitle = "s"\nhorizon_s = 0.2\n[[cases]]\nname = "a"\n'
        "displacement_m = [0.0, 0.0, 0.1]\n"
    )
    return f


@pytest.mark.parametrize("name", ["summary.json", "a.csv", "trim.json", io.MANIFEST_NAME])
@pytest.mark.parametrize("kind", ["fifo", "socket", "link", "dangling"])
def test_a_foreign_entry_where_a_run_writes_refuses_the_folder_up_front(
    tmp_path, capsys, name, kind
):
    """A FIFO, socket or link where a run writes one of its files: one line, exit 2, before any
    case runs; the entry and what a link points to stay as they were (a FIFO at summary.json
    hung a run rewriting it after every case; a link was replaced)."""
    out = tmp_path / "o"
    out.mkdir()
    outside = tmp_path / "outside.txt"
    outside.write_text("precious\n")
    p = out / name
    held = None
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "socket":
        held = socket.socket(socket.AF_UNIX)
        held.bind(str(p))
    elif kind == "link":
        p.symlink_to(outside)
    else:
        p.symlink_to(tmp_path / "nowhere")
    try:
        _refused(
            ["run", str(_tiny_scenario(tmp_path)), "--no-plots", "--out", str(out)],
            capsys,
            "--out",
            name,
        )
    finally:
        if held is not None:
            held.close()
    assert outside.read_text() == "precious\n"
    assert sorted(x.name for x in out.iterdir()) == [name]


def test_a_fifo_where_a_sweep_writes_refuses_it_up_front(tmp_path, capsys):
    f = tmp_path / "w.toml"
    f.write_text(
        'name = "w"\ntitle = "w"\nhorizon_s = 0.2\n[grid]\ndisplacement_z_m = [0.0, 0.1]\n'
    )
    out = tmp_path / "o"
    out.mkdir()
    os.mkfifo(out / "sweep.csv")
    _refused(["sweep", str(f), "--no-plots", "--out", str(out)], capsys, "--out", "FIFO")
    assert sorted(x.name for x in out.iterdir()) == ["sweep.csv"]


def test_a_link_given_as_a_file_output_is_followed_not_replaced(tmp_path, capsys):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    rc, err = _main([*GUSTS, "--out", str(link)], capsys)
    assert rc == 0, err
    assert link.is_symlink() and target.read_text().startswith("t_s,u_m_s")
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "nowhere.csv")
    _refused([*GUSTS, "--out", str(dangling)], capsys, "--out", "symbolic link to nothing")
    _refused(["linearize", "--npz", str(dangling)], capsys, "--npz", "symbolic link")
    assert dangling.is_symlink() and not (tmp_path / "nowhere.csv").exists()


def test_a_pseudo_terminal_master_is_no_sink(tmp_path, capsys):
    ptmx = tmp_path / "ptmx"
    try:
        os.mknod(ptmx, stat.S_IFCHR | 0o666, os.makedev(5, 2))
    except (PermissionError, OSError):
        pytest.skip("cannot make a device node here (not root)")
    _refused([*GUSTS, "--out", str(ptmx)], capsys, "--out", "character device")


@pytest.mark.parametrize("flag", ["--npz", "--mat"])
def test_linearize_archives_into_a_fifo_and_a_null_device(tmp_path, capsys, flag):
    """savez and savemat seek; the archive is made in memory and written in one piece, so a FIFO
    or the null device receives it (both failed: 'Illegal seek' after the work, a traceback)."""
    fifo = tmp_path / "lin"
    os.mkfifo(fifo)
    got: list = []
    t = _reader(fifo, got)
    rc, err = _main(["linearize", flag, str(fifo)], capsys)
    t.join(60)
    assert rc == 0, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and len(got[0]) > 1000
    dev = _private_null(tmp_path)
    rc, err = _main(["linearize", flag, str(dev)], capsys)
    assert rc == 0, err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "fig5b", "--no-plots", "--out", ""],
        ["study", "--out", ""],
        ["montecarlo", "alas_validation", "--samples", "1", "--no-plots", "--out", ""],
    ],
)
def test_an_empty_out_is_refused_not_taken_as_here(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    _refused(argv, capsys, "--out", "empty path")
    assert list(tmp_path.iterdir()) == []
