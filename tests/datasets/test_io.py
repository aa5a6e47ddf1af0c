import csv
import gc
import io
import os
import zipfile
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import pytest

from phasemp.datasets import (
    Demonstration,
    load_demonstrations,
    parabolas,
    reaching,
    save_demonstrations,
)
from phasemp.datasets.io import FORMAT_VERSION
from phasemp.errors import InvalidDemonstrationError, ModelFormatError, PhasempError

SUFFIXES = [".csv", ".npz"]


def assert_same(
    loaded: list[Demonstration], demos: list[Demonstration], with_phase: bool = True
) -> None:
    assert len(loaded) == len(demos)
    for got, want in zip(loaded, demos, strict=True):
        assert got.label == want.label
        np.testing.assert_array_equal(got.t, want.t, strict=True)
        np.testing.assert_array_equal(got.y, want.y, strict=True)
        assert np.signbit(got.y).tolist() == np.signbit(want.y).tolist()
        if with_phase:
            np.testing.assert_array_equal(got.phase, want.phase, strict=True)
        else:
            assert got.phase is None


def write_csv(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def small_demos() -> list[Demonstration]:
    return [
        Demonstration(
            np.array([0.0, 0.1, 0.2]), np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]), label="a"
        ),
        Demonstration(np.array([0.0, 0.5]), np.array([[0.0, 0.0], [1.0, 1.0]]), label="b"),
    ]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_reaching_set_round_trips_exactly(tmp_path: Path, suffix: str) -> None:
    demos = reaching(seed=4, n_train_per_class=3, n_test_per_class=0).train
    path = tmp_path / f"reaching{suffix}"
    save_demonstrations(path, demos)
    assert_same(load_demonstrations(path), demos)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_awkward_numbers_and_labels_round_trip_exactly(tmp_path: Path, suffix: str) -> None:
    y = np.array([[0.1 + 0.2, -0.0, 5e-324], [1e308, -1e-300, np.pi], [2.0**-1074, 1 / 3, -7.0]])
    labels = ["", 'comma, and "quotes"', "naïve\nnew line", "  spaces  "]
    demos = [
        Demonstration(
            np.array([0.0, 1 / 3, 0.7]) + k,
            y * (-1) ** k,
            label=label,
            phase=np.array([0.0, 0.1 + 0.2, 1.0]),
        )
        for k, label in enumerate(labels)
    ]
    path = tmp_path / f"awkward{suffix}"
    save_demonstrations(path, demos)
    assert_same(load_demonstrations(path), demos)


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("n_dims", [1, 3])
def test_other_dimensions_and_missing_phases_round_trip(
    tmp_path: Path, suffix: str, n_dims: int
) -> None:
    rng = np.random.default_rng(0)
    demos = [
        Demonstration(np.cumsum(rng.uniform(0.01, 1, 6)), rng.normal(size=(6, n_dims)))
        for _ in range(3)
    ]
    path = tmp_path / f"plain{suffix}"
    save_demonstrations(path, demos)
    assert_same(load_demonstrations(path), demos, with_phase=False)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_phases_are_dropped_unless_every_demonstration_has_one(tmp_path: Path, suffix: str) -> None:
    split = parabolas(seed=0, n_train=2, n_test=0)
    demos = [*split.train, Demonstration(np.array([0.0, 1.0]), np.zeros((2, 2)))]
    path = tmp_path / f"mixed{suffix}"
    save_demonstrations(path, demos)
    assert all(d.phase is None for d in load_demonstrations(path))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_pairs_of_t_and_y_can_be_saved(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"pairs{suffix}"
    save_demonstrations(path, [([0.0, 1.0], [[1.0], [2.0]])])
    (demo,) = load_demonstrations(str(path))
    assert demo.y.shape == (2, 1) and demo.label == ""


def test_csv_is_long_format_with_a_header_line(tmp_path: Path) -> None:
    path = tmp_path / "demos.csv"
    save_demonstrations(path, small_demos())
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "demo,label,t,y0,y1"
    assert lines[1] == "0,a,0,1,2"
    assert lines[4] == "1,b,0,0,0"
    assert len(lines) == 1 + 5


def test_csv_with_phase_has_a_phase_column(tmp_path: Path) -> None:
    path = tmp_path / "parabolas.csv"
    save_demonstrations(path, parabolas(n_train=1, n_test=0).train)
    assert path.read_text(encoding="utf-8").splitlines()[0] == "demo,label,t,y0,y1,phase"


def test_csv_written_by_hand_may_reorder_columns_and_have_blank_lines_and_a_bom(
    tmp_path: Path,
) -> None:
    path = tmp_path / "hand.csv"
    path.write_bytes(
        "\ufeffy0, t ,label,demo\n1.5,0,x,7\n\n2.5,0.25,x,7\n3,0,y,2\n4,1,y,2\n".encode()
    )
    first, second = load_demonstrations(path)
    assert (first.label, second.label) == ("x", "y")
    np.testing.assert_array_equal(first.t, [0.0, 0.25])
    np.testing.assert_array_equal(second.y, [[3.0], [4.0]])


def test_csv_rows_of_one_demonstration_need_not_be_contiguous(tmp_path: Path) -> None:
    path = write_csv(
        tmp_path / "mixed.csv", "demo,label,t,y0\n5,a,0,1\n2,b,0,2\n5,a,1,3\n2,b,1,4\n"
    )
    first, second = load_demonstrations(path)
    assert (first.label, second.label) == ("a", "b")
    np.testing.assert_array_equal(first.y[:, 0], [1.0, 3.0])
    np.testing.assert_array_equal(second.y[:, 0], [2.0, 4.0])


def test_npz_is_readable_without_pickle_and_has_a_format_version(tmp_path: Path) -> None:
    path = tmp_path / "demos.npz"
    save_demonstrations(path, small_demos())
    with np.load(path, allow_pickle=False) as archive:
        assert int(archive["format_version"]) == FORMAT_VERSION
        assert archive["labels"].dtype.kind == "U"
        assert archive["labels"].tolist() == ["a", "b"]
        assert archive["lengths"].tolist() == [3, 2]
        assert archive["y"].shape == (5, 2)
        assert "phase" not in archive.files


# --------------------------------------------------------------------------- bad CSV files

HEADER = "demo,label,t,y0,y1\n"

BAD_CSV = [
    (
        "",
        ModelFormatError,
        "demos.csv: expected a header line demo,label,t,y0,y1,...[,phase], got an empty file",
    ),
    ("demo,t,y0,y1\n0,0,1,2\n", ModelFormatError, "got 'demo,t,y0,y1' with no label"),
    ("demo,label,t\n0,a,0\n", ModelFormatError, "with no y0"),
    ("demo,label,t,y0,y2\n", ModelFormatError, "with no y1"),
    ("demo,label,t,y0,speed\n", ModelFormatError, "with the unknown speed"),
    ("demo,label,t,y0,y0\n", ModelFormatError, "expected each column once, got y0 twice"),
    (
        HEADER + "0,a,0,1,2\n0,a,0.1,1,x2\n",
        ModelFormatError,
        "demos.csv: line 3, column y1: expected a number, got 'x2'",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,0.1,,2\n",
        ModelFormatError,
        "line 3, column y0: expected a number, got ''",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,0.1,1,nan\n",
        InvalidDemonstrationError,
        "line 3, column y1: expected a finite number, got 'nan'",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,inf,1,2\n",
        InvalidDemonstrationError,
        "line 3, column t: expected a finite number, got 'inf'",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,0.1,1,2\n3,a,0,1,2\n3,a,0.2,1,2\n3,a,0.1,1,2\n",
        InvalidDemonstrationError,
        "demos.csv: demo 3: expected t of shape (n_steps,) strictly increasing, "
        "got a decrease at index 2",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,0,1,2\n",
        InvalidDemonstrationError,
        "demo 0: expected t of shape (n_steps,) strictly increasing, got a repeat at index 1",
    ),
    (
        HEADER + "0,a,0,1,2\n0,a,0.1,1,2\n1,b,0,1\n1,b,0.1,1\n",
        ModelFormatError,
        "line 4: expected 5 fields (demo,label,t,y0,y1) like the header, got 4",
    ),
    (
        HEADER + "0,a,0,1,2\n0.5,a,0.1,1,2\n",
        ModelFormatError,
        "line 3, column demo: expected an integer id, got '0.5'",
    ),
    (
        HEADER + "0,a,0,1,2\n0,b,0.1,1,2\n",
        InvalidDemonstrationError,
        "line 3: expected the label 'a' of the earlier rows of demo 0, got 'b'",
    ),
    (
        HEADER + "0,a,0,1,2\n",
        InvalidDemonstrationError,
        "demo 0: expected at least 2 samples per demonstration, got 1",
    ),
    (HEADER, InvalidDemonstrationError, "demos.csv: expected at least one data row, got none"),
    (
        "demo,label,t,y0,phase\n0,a,0,1,0\n0,a,1,1,1.5\n",
        InvalidDemonstrationError,
        "demo 0: expected phase in [0, 1], got 1.5 at sample 1",
    ),
    (
        HEADER + '0,"a,0,1,2\n' + "x" * 200_000 + "\n",
        ModelFormatError,
        "expected CSV, got a malformed line: field larger than field limit",
    ),
]


@pytest.mark.parametrize(("text", "error", "message"), BAD_CSV)
def test_bad_csv_raises_the_right_error_with_what_was_expected_and_what_came(
    tmp_path: Path, text: str, error: type[Exception], message: str
) -> None:
    path = write_csv(tmp_path / "demos.csv", text)
    with pytest.raises(error) as info:
        load_demonstrations(path)
    assert message in str(info.value)
    assert str(info.value).startswith("demos.csv: ")


def test_csv_that_is_not_utf8_raises_model_format_error(tmp_path: Path) -> None:
    path = tmp_path / "demos.csv"
    path.write_bytes(HEADER.encode() + b"0,\xff,0,1,2\n")
    with pytest.raises(ModelFormatError, match=r"expected UTF-8 text, got the byte 0xff"):
        load_demonstrations(path)


# --------------------------------------------------------------------------- bad NPZ files


def write_npz(path: Path, **overrides: np.ndarray | None) -> Path:
    arrays: dict[str, Any] = {
        "format_version": np.array(FORMAT_VERSION),
        "t": np.array([0.0, 0.1, 0.0, 0.2]),
        "y": np.zeros((4, 2)),
        "lengths": np.array([2, 2]),
        "labels": np.array(["a", "b"]),
    }
    arrays.update(overrides)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


BAD_NPZ = [
    ({"format_version": np.array(2)}, ModelFormatError, "expected format_version 1, got 2"),
    (
        {"format_version": None},
        ModelFormatError,
        "expected an integer format_version, got no such entry",
    ),
    (
        {"format_version": np.array("1")},
        ModelFormatError,
        "expected an integer format_version, got '1'",
    ),
    (
        {"labels": None},
        ModelFormatError,
        "expected the entries format_version, t, y, lengths, labels, got no labels",
    ),
    (
        {"t": np.array(["0", "1", "2", "3"])},
        ModelFormatError,
        "expected t real, of shape (n_samples,), got dtype <U1 and shape (4,)",
    ),
    (
        {"y": np.zeros((3, 2))},
        ModelFormatError,
        "expected y real, of shape (4, n_dims), got dtype float64 and shape (3, 2)",
    ),
    ({"lengths": np.array([2.0, 2.0])}, ModelFormatError, "expected lengths integer"),
    (
        {"lengths": np.array([2, 1])},
        ModelFormatError,
        "expected lengths >= 0 summing to 4 (the samples in t), got a sum of 3",
    ),
    (
        {"labels": np.array(["a"])},
        ModelFormatError,
        "expected labels unicode, of shape (2,), got dtype <U1 and shape (1,)",
    ),
    ({"labels": np.array([b"a", b"b"])}, ModelFormatError, "expected labels unicode"),
    ({"phase": np.zeros(3)}, ModelFormatError, "expected phase real, of shape (4,)"),
    (
        {"phase": np.array([0.0, 1.0, 0.0, np.nan])},
        InvalidDemonstrationError,
        "demo 1: expected phase in [0, 1], got nan at sample 1",
    ),
    (
        {"y": np.array([[0.0, 0], [0, 0], [np.inf, 0], [0, 0]])},
        InvalidDemonstrationError,
        "demos.npz: demo 1: expected finite y, got inf at sample 0, dimension 0",
    ),
    (
        {"t": np.array([0.0, 0.1, 0.2, 0.2])},
        InvalidDemonstrationError,
        "demo 1: expected t of shape (n_steps,) strictly increasing, got a repeat at index 1",
    ),
    (
        {"lengths": np.array([4, 0]), "t": np.arange(4.0)},
        InvalidDemonstrationError,
        "demo 1: expected at least 2 samples per demonstration, got 0",
    ),
]


@pytest.mark.parametrize(("overrides", "error", "message"), BAD_NPZ)
def test_bad_npz_raises_the_right_error_with_what_was_expected_and_what_came(
    tmp_path: Path, overrides: dict[str, np.ndarray | None], error: type[Exception], message: str
) -> None:
    path = write_npz(tmp_path / "demos.npz", **overrides)
    with pytest.raises(error) as info:
        load_demonstrations(path)
    assert message in str(info.value)
    assert str(info.value).startswith("demos.npz: ")


def test_npz_with_an_object_array_is_refused_without_unpickling(tmp_path: Path) -> None:
    path = write_npz(tmp_path / "demos.npz", labels=np.array(["a", 2], dtype=object))
    with pytest.raises(ModelFormatError, match="got a corrupted one .*allow_pickle"):
        load_demonstrations(path)


def test_a_file_that_is_not_a_zip_archive_raises_model_format_error(tmp_path: Path) -> None:
    path = tmp_path / "demos.npz"
    np.save(tmp_path / "single.npy", np.zeros(3))
    os.replace(tmp_path / "single.npy", path)
    with pytest.raises(ModelFormatError, match="got a corrupted one .*not a zip file") as info:
        load_demonstrations(path)
    assert isinstance(info.value.__cause__, zipfile.BadZipFile)


def valid_npz_bytes(tmp_path: Path) -> bytes:
    path = tmp_path / "valid.npz"
    save_demonstrations(path, reaching(n_train_per_class=1, n_test_per_class=0).train)
    return path.read_bytes()


def test_truncated_npz_raises_model_format_error(tmp_path: Path) -> None:
    data = valid_npz_bytes(tmp_path)
    path = tmp_path / "demos.npz"
    for size in [0, 10, 100, len(data) // 2, len(data) - 30, len(data) - 1]:
        path.write_bytes(data[:size])
        with pytest.raises(ModelFormatError):
            load_demonstrations(path)


def test_corrupted_npz_raises_only_phasemp_errors(tmp_path: Path) -> None:
    data = valid_npz_bytes(tmp_path)
    path = tmp_path / "demos.npz"
    rng = np.random.default_rng(0)
    for position in rng.choice(len(data), size=300, replace=False):
        corrupted = bytearray(data)
        corrupted[position] ^= 0xFF
        path.write_bytes(bytes(corrupted))
        try:
            load_demonstrations(path)
        except PhasempError:
            pass  # any other exception fails the test


def test_a_damaged_entry_is_named_in_the_error(tmp_path: Path) -> None:
    data = bytearray(valid_npz_bytes(tmp_path))
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as archive:
        info = archive.getinfo("y.npy")
    data[info.header_offset + 30 + len(info.filename) + 200] ^= 0xFF  # inside the y data
    path = tmp_path / "demos.npz"
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFormatError, match="got a corrupted entry 'y.npy'"):
        load_demonstrations(path)


# ------------------------------------------------------------------------ paths and suffixes


@pytest.mark.parametrize("name", ["demos.txt", "demos", "demos.csv.gz"])
def test_unknown_suffix_raises_model_format_error_on_save_and_load(
    tmp_path: Path, name: str
) -> None:
    message = f"expected a file name ending in .csv or .npz, got '{name}'"
    with pytest.raises(ModelFormatError, match=message.replace(".", r"\.")):
        save_demonstrations(tmp_path / name, small_demos())
    with pytest.raises(ModelFormatError, match=message.replace(".", r"\.")):
        load_demonstrations(tmp_path / name)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".CSV", ".Npz"])
def test_suffix_case_does_not_matter(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"demos{suffix}"
    save_demonstrations(path, small_demos())
    assert_same(load_demonstrations(path), small_demos(), with_phase=False)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_loading_a_missing_file_raises_file_not_found(tmp_path: Path, suffix: str) -> None:
    with pytest.raises(FileNotFoundError):
        load_demonstrations(tmp_path / f"missing{suffix}")


# -------------------------------------------------------------------- nothing is half-made


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize(
    ("demos", "message"),
    [
        ([], "expected at least 1 demonstrations, got 0"),
        (
            [
                Demonstration(np.arange(2.0), np.zeros((2, 2))),
                Demonstration(np.arange(2.0), np.zeros((2, 3))),
            ],
            "expected every demonstration to have 2 dimensions like the first, got 3 in "
            "demonstration 1",
        ),
        (
            [(np.array([0.0, 0.0]), np.zeros(2))],
            "demonstration 0: expected t of shape (n_steps,) strictly increasing",
        ),
    ],
)
def test_saving_invalid_demonstrations_raises_and_leaves_an_old_file_intact(
    tmp_path: Path, suffix: str, demos: list[object], message: str
) -> None:
    path = tmp_path / f"demos{suffix}"
    save_demonstrations(path, small_demos())
    before = path.read_bytes()
    with pytest.raises(InvalidDemonstrationError) as info:
        save_demonstrations(path, demos)
    assert message in str(info.value)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_a_write_that_fails_midway_leaves_no_file_and_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, suffix: str
) -> None:
    def broken(*args: object, **kwargs: object) -> NoReturn:
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    monkeypatch.setattr(csv, "writer", broken)
    path = tmp_path / f"demos{suffix}"
    with pytest.raises(OSError, match="disk full"):
        save_demonstrations(path, small_demos())
    assert list(tmp_path.iterdir()) == []


BAD_FILES = [
    ("demos.csv", (HEADER + "0,a,0,1,2\n0,a,0.1,1,nan\n").encode()),
    ("demos.csv", (HEADER + "0,a,0,1,oops\n").encode()),
    ("demos.npz", b"PK\x03\x04 this is no archive"),
    ("demos.npz", None),  # a valid archive of another format version
]


@pytest.mark.filterwarnings("error::ResourceWarning")
@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize(("name", "content"), BAD_FILES)
def test_loading_a_bad_file_changes_nothing_on_disk_and_leaves_no_file_open(
    tmp_path: Path, name: str, content: bytes | None
) -> None:
    path = tmp_path / name
    if content is None:
        write_npz(path, format_version=np.array(99))
    else:
        path.write_bytes(content)
    before = path.read_bytes()
    with pytest.raises(PhasempError):
        load_demonstrations(path)
    gc.collect()  # an unclosed file would warn here, and the warning is an error
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [name]
