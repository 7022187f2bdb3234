"""urdfdyn.trajectory: the CSV contract, chunked streaming and differentiation.

Uses a stand-in model object (only joint_names / joints / urdf_joints are read), so these
tests do not depend on URDF loading.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from urdfdyn.errors import TrajectoryError
from urdfdyn.trajectory import (
    Chunk,
    atomic_output,
    format_rows,
    gradient,
    iter_chunks,
    output_header,
    read_columns,
    read_torque_columns,
    read_torques,
    read_trajectory,
    trajectory_header,
    write_csv,
)


def fake_model(coords, fixed=(), mimic=()):
    """coords: coordinate names; fixed: fixed joint names; mimic: (name, driver) pairs."""
    joints = [SimpleNamespace(name=n, mimic=None, coordinate=k) for k, n in enumerate(coords)]
    joints += [
        SimpleNamespace(name=n, coordinate=-1,
                        mimic=SimpleNamespace(joint=d, multiplier=2.0, offset=0.5))
        for n, d in mimic
    ]
    urdf = [(j.name, "revolute", "l", "l") for j in joints]
    urdf += [(n, "fixed", "l", "l") for n in fixed]
    return SimpleNamespace(joint_names=tuple(coords), joints=tuple(joints), urdf_joints=tuple(urdf))


MODEL = fake_model(["a", "b"], fixed=["tool"], mimic=[("m", "a")])


def write(tmp_path: Path, text: str, name: str = "traj.csv", newline: str = "\n") -> Path:
    p = tmp_path / name
    p.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return p


def csv_text(header, rows) -> str:
    return ",".join(header) + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in rows)


def smooth(n=60, seed=0, jitter=0.4):
    """A smooth trajectory on non-uniform t with its exact derivatives."""
    rng = np.random.default_rng(seed)
    h = 1e-3
    t = np.arange(n) * h + rng.uniform(-jitter, jitter, n) * h
    t.sort()
    w = np.array([3.0, 5.0])
    phase = np.outer(t, w) + np.array([0.3, -1.0])
    q = np.sin(phase)
    qd = w * np.cos(phase)
    qdd = -(w**2) * np.sin(phase)
    return t, q, qd, qdd


def full_file(tmp_path, n=60, with_qd=True, with_qdd=True, seed=0, name="traj.csv"):
    t, q, qd, qdd = smooth(n, seed)
    header = ["t", "q_a", "q_b"]
    cols = [t[:, None], q]
    if with_qd:
        header += ["qd_a", "qd_b"]
        cols.append(qd)
    if with_qdd:
        header += ["qdd_a", "qdd_b"]
        cols.append(qdd)
    return write(tmp_path, csv_text(header, np.hstack(cols).tolist()), name), (t, q, qd, qdd)


# --- header ----------------------------------------------------------------------------------


def test_columns_any_order_whitespace_crlf_bom(tmp_path):
    text = "\ufeff qdd_b , q_b,t ,qdd_a,q_a, qd_b,qd_a ,note\n"
    text += " 9 , 2 , 0.5 , 8 , 1 , 4 , 3 , hello\n"
    p = write(tmp_path, text, newline="\r\n")
    lay = read_columns(p, MODEL)
    assert lay.header[0] == "qdd_b"
    assert (lay.t, lay.q, lay.qd, lay.qdd) == (2, (4, 1), (6, 5), (3, 0))
    assert lay.ignored == ("note",)
    (c,) = list(iter_chunks(p, MODEL))
    t, q, qd, qdd = c
    assert t.tolist() == [0.5] and c.t_text == ["0.5"]
    assert q.tolist() == [[1, 2]] and qd.tolist() == [[3, 4]] and qdd.tolist() == [[8, 9]]
    assert c.first_line == 2


@pytest.mark.parametrize(
    "names",
    [["d_1", "q_2", "a-b.c", "ellbogen_ü"], ["qd_x", "x", "q_"], ["with space", "q"]],
)
def test_awkward_joint_names(tmp_path, names):
    model = fake_model(names)
    header = ["t"] + [f"{p}{n}" for p in ("qdd_", "q_", "qd_") for n in reversed(names)]
    row = list(range(1, len(header) + 1))
    p = write(tmp_path, ",".join(header) + "\n" + ",".join(map(str, row)) + "\n")
    lay = read_columns(p, model)
    (c,) = list(iter_chunks(p, model))
    for k, n in enumerate(names):
        assert c.q[0, k] == row[header.index("q_" + n)]
        assert c.qd[0, k] == row[header.index("qd_" + n)]
        assert c.qdd[0, k] == row[header.index("qdd_" + n)]
    assert lay.ignored == ()


def test_quoted_header_names_with_comma(tmp_path):
    model = fake_model(["a,b"])
    p = write(tmp_path, 't,"q_a,b","qd_a,b","qdd_a,b"\n0,1,2,3\n')
    (c,) = list(iter_chunks(p, model))
    assert c.q.tolist() == [[1.0]] and c.qdd.tolist() == [[3.0]]
    assert output_header(model.joint_names, True) == 't,"tau_a,b"\n'


def test_prefixes_cannot_be_ambiguous(tmp_path):
    """q_, qd_ and qdd_ differ where the first has its '_', so a name has one reading:
    qd_x is qd of joint x, q_d_x is q of joint d_x, even when both joints exist."""
    model = fake_model(["x", "d_x", "dd_x"])
    p = write(tmp_path, "t,qd_x,q_d_x,q_x,qdd_x,q_dd_x,qd_d_x,qd_dd_x,qdd_d_x,qdd_dd_x\n"
                        "0,1,2,3,4,5,6,7,8,9\n")
    lay = read_columns(p, model)
    assert (lay.q, lay.qd, lay.qdd) == ((3, 2, 5), (1, 6, 7), (4, 8, 9))


@pytest.mark.parametrize(
    ("header", "expected"),
    [
        ("t,q_a,q_b,q_c", "column 'q_c': no joint named 'c'"),
        ("t,q_a,q_bb", "column 'q_bb': no joint named 'bb' (did you mean 'q_b'?)"),
        ("t,q_a,q_b,q_tool", "column 'q_tool': joint 'tool' is fixed"),
        ("t,q_a,q_b,qd_m", "column 'qd_m': joint 'm' is a coupled mimic of 'a'"),
        ("t,q_a", "line 1: missing column 'q_b'"),
        ("t,qd_a,qd_b", "line 1: missing columns 'q_a', 'q_b'"),
        ("t,q_a,q_b,qd_a", "qd_* columns must be given for every joint or none; missing 'qd_b'"),
        ("t,q_a,q_b,qdd_b", "missing 'qdd_a'"),
        ("q_a,q_b", "no 't' column, so qd_* and qdd_* cannot be derived"),
        ("q_a,q_b,qd_a,qd_b", "no 't' column, so qdd_* cannot be derived"),
        ("t,q_a,q_b,q_a", "duplicate column 'q_a' (columns 2 and 4)"),
        ("t,q_a, q_b ,q_b", "duplicate column 'q_b' (columns 3 and 4)"),
        ("t,q_a,q_b,,x", "line 1, column 4: empty column name"),
    ],
)
def test_header_errors(tmp_path, header, expected):
    p = write(tmp_path, header + "\n" + ",".join(["0"] * len(header.split(","))) + "\n")
    with pytest.raises(TrajectoryError) as e:
        read_columns(p, MODEL)
    assert str(e.value).startswith(f"{p}: ")
    assert expected in str(e.value)
    assert "\n" not in str(e.value)


def test_mimic_message_says_which_joint_it_mimics(tmp_path):
    p = write(tmp_path, "t,q_a,q_b,q_m\n0,1,2,3\n")
    with pytest.raises(TrajectoryError, match=r"coupled mimic of 'a' \(multiplier 2, offset 0.5\)"):
        read_columns(p, MODEL)


def test_derivatives_given_no_t_needed(tmp_path):
    p = write(tmp_path, "q_a,q_b,qd_a,qd_b,qdd_a,qdd_b\n1,2,3,4,5,6\n")
    (c,) = list(iter_chunks(p, MODEL))
    assert c.t is None and c.t_text is None
    assert c.qdd.tolist() == [[5, 6]]


# --- cells and rows --------------------------------------------------------------------------

HEAD = "t,q_a,q_b,qd_a,qd_b,qdd_a,qdd_b,note\n"
GOOD = "0.1,1,2,3,4,5,6,x\n"


@pytest.mark.parametrize(
    ("bad_row", "expected"),
    [
        ("0.1,1,abc,3,4,5,6,x\n", "line 4, column 'q_b': 'abc' is not a number"),
        ("0.1,1,,3,4,5,6,x\n", "line 4, column 'q_b': empty cell"),
        ("0.1,1,  ,3,4,5,6,x\n", "line 4, column 'q_b': empty cell"),
        ("0.1,1,2,nan,4,5,6,x\n", "line 4, column 'qd_a': 'nan' is not a finite number"),
        ("0.1,1,2,3,-inf,5,6,x\n", "line 4, column 'qd_b': '-inf' is not a finite number"),
        ("0.1,1,2,3,4,1e999,6,x\n", "line 4, column 'qdd_a': '1e999' is not a finite number"),
        ("inf,1,2,3,4,5,6,x\n", "line 4, column 't': 'inf' is not a finite number"),
        ("0.1,1,2,3,4,5,1_0,x\n", "line 4, column 'qdd_b': '1_0' is not a number"),
        ("0.1,1,2,3,4,5,٣,x\n", "line 4, column 'qdd_b': '٣' is not a number"),
        ('0.1,1,"2,3,4,5,6,x\n', "line 4: malformed quoting"),
        ('0.1,1,"2"x,3,4,5,6,x\n', "line 4: malformed quoting"),
        ("0.1,1,2,3,4,5,6\n", "line 4: 7 fields, expected 8 like the header"),
        ("0.1,1,2,3,4,5,6,x,y\n", "line 4: 9 fields, expected 8 like the header"),
        ("\n", "line 4: empty line"),
        ("  \r\n", "line 4: empty line"),
    ],
)
@pytest.mark.parametrize("chunk_rows", [1, 2, 1000])
def test_cell_errors_name_line_and_column(tmp_path, bad_row, expected, chunk_rows):
    p = write(tmp_path, HEAD + GOOD + GOOD + bad_row + GOOD)
    with pytest.raises(TrajectoryError) as e:
        list(iter_chunks(p, MODEL, chunk_rows=chunk_rows))
    assert str(e.value).startswith(f"{p}: {expected}")
    assert "\n" not in str(e.value)


def test_quoted_numbers_are_numbers(tmp_path):
    p = write(tmp_path, HEAD + '0.1,1," 2 ",3,4,5,6,"x,y"\n')
    assert read_trajectory(p, MODEL).q.tolist() == [[1.0, 2.0]]


def test_first_bad_cell_in_file_order_wins(tmp_path):
    p = write(tmp_path, HEAD + "0.1,1,2,3,4,5,6,x\n0.2,1,nan,3,zz,5,6,x\n0.3,q,2,3,4,5,6,x\n")
    with pytest.raises(TrajectoryError, match=r"line 3, column 'q_b': 'nan'"):
        list(iter_chunks(p, MODEL))


def test_ignored_columns_are_not_read(tmp_path):
    text = "t,label,q_a,q_b,qd_a,qd_b,qdd_a,qdd_b,extra\n"
    text += '0,"swing, left",1,2,3,4,5,6,\n1,stance,1,2,3,4,5,6,n/a\n'
    p = write(tmp_path, text)
    assert read_columns(p, MODEL).ignored == ("label", "extra")
    tr = read_trajectory(p, MODEL)
    assert tr.q.tolist() == [[1, 2], [1, 2]] and tr.t_text == ["0", "1"]


def test_quoted_numbers_in_a_quoted_file(tmp_path):
    p = write(tmp_path, 't,label,q_a,q_b,qd_a,qd_b,qdd_a,qdd_b\n0,"a,b",1,2,3,4,5,x\n')
    with pytest.raises(TrajectoryError, match=r"line 2, column 'qdd_b': 'x' is not a number"):
        list(iter_chunks(p, MODEL))


def test_trailing_blank_lines_are_ignored(tmp_path):
    for chunk_rows in (1, 2, 3, 100):
        p = write(tmp_path, HEAD + GOOD + GOOD + "\n \n\n", newline="\r\n")
        assert read_trajectory(p, MODEL, chunk_rows=chunk_rows).q.shape == (2, 2)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "the file is empty"),
        ("\n\n  \n", "the file is empty (only blank lines)"),
        (HEAD, "no data rows after the header"),
        (HEAD + "\n\n", "no data rows after the header"),
        ("\n" + HEAD + GOOD, "line 1: the header row is empty"),
    ],
)
def test_empty_files(tmp_path, text, expected):
    p = write(tmp_path, text)
    with pytest.raises(TrajectoryError) as e:
        list(iter_chunks(p, MODEL))
    assert str(e.value) == f"{p}: {expected}"


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(TrajectoryError, match="no such file"):
        read_columns(tmp_path / "nope.csv", MODEL)
    with pytest.raises(TrajectoryError, match="is a directory"):
        read_columns(tmp_path, MODEL)


def test_not_utf8(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes(HEAD.encode() + GOOD.encode() + b"0.2,1,2,3,4,5,6,\xe9\n")
    with pytest.raises(TrajectoryError, match=r"line 3: not valid UTF-8"):
        list(iter_chunks(p, MODEL))


def test_streams_without_reading_the_whole_file(tmp_path):
    """The first chunk arrives before a problem far down the file is reached."""
    p = write(tmp_path, HEAD + GOOD * 500 + "0.1,oops,2,3,4,5,6,x\n")
    it = iter_chunks(p, MODEL, chunk_rows=50)
    first = next(it)
    assert first.n_rows == 50 and first.first_line == 2
    with pytest.raises(TrajectoryError, match="line 502, column 'q_a'"):
        list(it)


# --- differentiation -------------------------------------------------------------------------


def test_gradient_matches_numpy_on_nonuniform_spacing():
    t, q, _, _ = smooth(40)
    ours = gradient(q, t)
    ref = np.gradient(q, t, axis=0, edge_order=2)
    np.testing.assert_allclose(ours, ref, rtol=1e-13, atol=1e-13)
    # quadratics are differentiated exactly, ends included
    f = 3 * t**2 - t + 2
    np.testing.assert_allclose(gradient(f, t), 6 * t - 1, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("with_qd", "with_qdd"), [(False, False), (True, False), (False, True)])
def test_derived_groups_are_accurate(tmp_path, with_qd, with_qdd):
    p, (_, q, qd, qdd) = full_file(tmp_path, 300, with_qd, with_qdd)
    tr = read_trajectory(p, MODEL)
    assert tr.layout.derives
    np.testing.assert_array_equal(tr.q, q)
    inner = slice(3, -3)
    assert np.abs(tr.qd - qd).max() <= 1e-4 * np.abs(qd).max()
    assert np.abs(tr.qdd - qdd)[inner].max() <= 1e-3 * np.abs(qdd).max()
    if with_qd:
        np.testing.assert_array_equal(tr.qd, qd)
    if with_qdd:
        np.testing.assert_array_equal(tr.qdd, qdd)


@pytest.mark.parametrize(("with_qd", "with_qdd"), [(False, False), (True, False), (False, True)])
def test_chunked_differentiation_is_bit_identical(tmp_path, with_qd, with_qdd):
    n = 101
    p, (t, q, qd, qdd) = full_file(tmp_path, n, with_qd, with_qdd)
    expect_qd = qd if with_qd else gradient(q, t)
    expect_qdd = qdd if with_qdd else gradient(expect_qd, t)
    for chunk_rows in [*range(1, 12), 16, 33, 50, 99, 100, 101, 102, 10**6]:
        chunks = list(iter_chunks(p, MODEL, chunk_rows=chunk_rows))
        got_qd = np.concatenate([c.qd for c in chunks])
        got_qdd = np.concatenate([c.qdd for c in chunks])
        assert np.array_equal(got_qd, expect_qd), chunk_rows
        assert np.array_equal(got_qdd, expect_qdd), chunk_rows
        assert np.array_equal(np.concatenate([c.t for c in chunks]), t)
        lines = [c.first_line for c in chunks]
        sizes = [c.n_rows for c in chunks]
        assert lines == [2 + sum(sizes[:i]) for i in range(len(sizes))]
        assert sum(sizes) == n
        if chunk_rows >= 4:
            assert max(sizes) <= chunk_rows + 3


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_short_files_differentiate_like_the_whole(tmp_path, n):
    p, (t, q, _, _) = full_file(tmp_path, n, False, False)
    for chunk_rows in (1, 2, 3, 100):
        tr = read_trajectory(p, MODEL, chunk_rows=chunk_rows)
        assert np.array_equal(tr.qd, gradient(q, t))
        assert np.array_equal(tr.qdd, gradient(gradient(q, t), t))


@pytest.mark.parametrize("n", [1, 2])
def test_too_few_rows_to_differentiate(tmp_path, n):
    p, _ = full_file(tmp_path, n, True, False)
    with pytest.raises(TrajectoryError) as e:
        list(iter_chunks(p, MODEL))
    assert str(e.value).startswith(f"{p}: {n} data row")
    assert "needs at least 3" in str(e.value)


@pytest.mark.parametrize("chunk_rows", [1, 2, 3, 4, 5, 100])
@pytest.mark.parametrize(("i", "value"), [(1, 0.0), (4, 0.003), (6, 0.001)])
def test_time_must_increase_to_differentiate(tmp_path, chunk_rows, i, value):
    rows = [[k / 1000, 1.0, 2.0] for k in range(10)]
    rows[i][0] = value
    p = write(tmp_path, csv_text(["t", "q_a", "q_b"], rows))
    with pytest.raises(TrajectoryError) as e:
        list(iter_chunks(p, MODEL, chunk_rows=chunk_rows))
    line = i + 2
    bad = line if rows[i][0] <= rows[i - 1][0] else line + 1
    assert str(e.value).startswith(f"{p}: line {bad}, column 't': t = ")
    assert f"on line {bad - 1}" in str(e.value)


def test_time_need_not_increase_when_nothing_is_derived(tmp_path):
    p = write(tmp_path, HEAD + "1,1,2,3,4,5,6,x\n0,1,2,3,4,5,6,x\n")
    assert read_trajectory(p, MODEL).t.tolist() == [1.0, 0.0]


# --- output ----------------------------------------------------------------------------------


def test_format_rows_round_trips_and_echoes_t():
    v = np.array([[0.1, -0.0, 1e-320], [1 / 3, 2.5e300, -7.0]])
    text = format_rows(v, ["0.50", "1e-3"])
    assert text.splitlines()[0].startswith("0.50,0.1,-0.0,")
    assert text.splitlines()[1].startswith("1e-3,")
    back = np.array([[float(x) for x in line.split(",")[1:]] for line in text.splitlines()])
    assert np.array_equal(back, v) and np.signbit(back[0, 1])
    assert format_rows(v) == "".join(",".join(repr(float(x)) for x in r) + "\n" for r in v)
    assert format_rows(np.empty((0, 3))) == ""


def test_write_csv_and_atomic_output(tmp_path):
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    n = write_csv(out, ["a", "b"], [(["0"], np.array([[1.0, 2.0]]))], with_t=True)
    assert n == 1 and out.read_text() == "t,tau_a,tau_b\n0,1.0,2.0\n"
    mode = stat.S_IMODE(os.stat(out).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask

    def failing():
        yield None, np.array([[1.0, 2.0]])
        raise TrajectoryError("boom")

    with pytest.raises(TrajectoryError, match="boom"):
        write_csv(out, ["a", "b"], failing(), with_t=False)
    assert out.read_text() == "t,tau_a,tau_b\n0,1.0,2.0\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]

    with pytest.raises(TrajectoryError, match=r"output directory .* does not exist"):
        with atomic_output(tmp_path / "no" / "x.csv"):
            pass


def test_chunk_unpacks_to_four_arrays(tmp_path):
    p, _ = full_file(tmp_path, 5)
    (c,) = list(iter_chunks(p, MODEL))
    assert isinstance(c, Chunk)
    t, q, qd, qdd = c
    assert t.shape == (5,) and q.shape == qd.shape == qdd.shape == (5, 2)


# --- torque tables (urdfdyn forward) ---------------------------------------------------------


def test_torques_by_name_any_order_ignored_columns(tmp_path):
    text = ' tau_b ,note,t,"tau_a"\r\n1,x,0.5,2\r\n3,y,0.75,4\r\n\r\n'
    p = write(tmp_path, "\ufeff" + text, newline="\n")
    for chunk_rows in (1, 2, 100):
        tq = read_torques(p, MODEL, chunk_rows=chunk_rows)
        assert tq.t.tolist() == [0.5, 0.75] and tq.t_text == ["0.5", "0.75"]
        assert tq.tau.tolist() == [[2.0, 1.0], [4.0, 3.0]]
        assert tq.n_rows == 2 and tq.layout.ignored == ("note",)
    layout = read_torque_columns(p, MODEL)
    assert layout.t == 2 and layout.tau == (3, 0) and layout.used == (2, 3, 0)


def test_torques_big_file_in_chunks(tmp_path):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(1e-4, 1e-3, 500))
    tau = rng.normal(size=(500, 2))
    p = write(tmp_path, csv_text(["tau_a", "t", "tau_b"],
                                 np.column_stack([tau[:, 0], t, tau[:, 1]]).tolist()))
    for chunk_rows in (1, 7, 499, 500, 16384):
        tq = read_torques(p, MODEL, chunk_rows=chunk_rows)
        assert np.array_equal(tq.t, t) and np.array_equal(tq.tau, tau), chunk_rows


@pytest.mark.parametrize(
    ("header", "expected"),
    [
        ("t,tau_a,tau_b,tau_c", "line 1, column 'tau_c': no joint named 'c'"),
        ("t,tau_a,tau_bb", "column 'tau_bb': no joint named 'bb' (did you mean 'tau_b'?)"),
        ("t,tau_a,tau_b,tau_tool", "column 'tau_tool': joint 'tool' is fixed"),
        ("t,tau_a,tau_b,tau_m", "column 'tau_m': joint 'm' is a coupled mimic of 'a'"),
        ("t,tau_a", "line 1: missing column 'tau_b'"),
        ("t,q_a,q_b", "line 1: missing columns 'tau_a', 'tau_b'"),
        ("tau_a,tau_b", "line 1: missing column 't'"),
        ("t,tau_a,tau_b,tau_a", "duplicate column 'tau_a' (columns 2 and 4)"),
        ("t,tau_a,tau_b,", "line 1, column 4: empty column name"),
        ("t,tau_a,tau_b,tau_", "column 'tau_': no joint named ''"),
    ],
)
def test_torque_header_errors(tmp_path, header, expected):
    n = len(header.split(","))
    p = write(tmp_path, header + "\n" + ",".join(["0"] * n) + "\n" + ",".join(["1"] * n) + "\n")
    for read in (read_torque_columns, read_torques):
        with pytest.raises(TrajectoryError) as e:
            read(p, MODEL)
        assert str(e.value).startswith(f"{p}: ") and expected in str(e.value), str(e.value)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("chunk_rows", [1, 2, 3, 100])
@pytest.mark.parametrize(("i", "value"), [(1, 0.0), (4, 0.003), (6, 0.001), (9, 0.008)])
def test_torque_time_must_increase(tmp_path, chunk_rows, i, value):
    rows = [[k / 1000, 1.0, 2.0] for k in range(10)]
    rows[i][0] = value
    p = write(tmp_path, csv_text(["t", "tau_a", "tau_b"], rows))
    with pytest.raises(TrajectoryError) as e:
        read_torques(p, MODEL, chunk_rows=chunk_rows)
    line = i + 2
    bad = line if rows[i][0] <= rows[i - 1][0] else line + 1
    msg = str(e.value)
    assert msg.startswith(f"{p}: line {bad}, column 't': t = "), msg
    assert f"on line {bad - 1} (t must be strictly increasing)" in msg


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("t,tau_a,tau_b\n", "no data rows after the header"),
        ("t,tau_a,tau_b\n0,1,2\n", "1 data row; integrating needs at least 2"),
        ("t,tau_a,tau_b\n0,1,2\n1,nan,2\n", "line 3, column 'tau_a': 'nan' is not a finite"),
        ("t,tau_a,tau_b\n0,1,2\n1,2\n", "line 3: 2 fields, expected 3"),
        ("t,tau_a,tau_b\n0,1,\n1,2,3\n", "line 2, column 'tau_b': empty cell"),
        ("", "the file is empty"),
    ],
)
def test_torque_cell_and_length_errors(tmp_path, text, expected):
    p = write(tmp_path, text)
    with pytest.raises(TrajectoryError) as e:
        read_torques(p, MODEL)
    assert str(e.value).startswith(f"{p}: ") and expected in str(e.value), str(e.value)


def test_trajectory_header_is_what_the_reader_reads(tmp_path):
    assert trajectory_header(["a", "b"]) == "t,q_a,q_b,qd_a,qd_b,qdd_a,qdd_b\n"
    assert trajectory_header(["x,y"], with_t=False) == '"q_x,y","qd_x,y","qdd_x,y"\n'
    rows = np.arange(12.0).reshape(2, 6)
    p = write(tmp_path, trajectory_header(MODEL.joint_names) + format_rows(rows, ["0", "1"]))
    tr = read_trajectory(p, MODEL)
    assert np.array_equal(np.hstack([tr.q, tr.qd, tr.qdd]), rows)
