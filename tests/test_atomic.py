"""Files written whole or not at all (voodoo_cli.atomic)."""

import os

import pytest

from voodoo_cli.atomic import TemporaryBeside, write_bytes_atomically, write_text_atomically
from voodoo_cli.errors import VoodooError


def test_written_bytes_and_text_are_exact(tmp_path):
    data = bytes(range(256)) * 3
    write_bytes_atomically(tmp_path / "a.bin", data)
    assert (tmp_path / "a.bin").read_bytes() == data
    text = "line one\r\nzwei – drei\nno end"
    write_text_atomically(tmp_path / "a.txt", text)
    assert (tmp_path / "a.txt").read_bytes() == text.encode("utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "a.txt"]


def test_a_second_write_replaces_the_file(tmp_path):
    write_text_atomically(tmp_path / "a.txt", "old, longer content")
    write_text_atomically(tmp_path / "a.txt", "new")
    assert (tmp_path / "a.txt").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_the_file_has_the_users_usual_permissions(tmp_path):
    write_bytes_atomically(tmp_path / "a.bin", b"x")
    (tmp_path / "ordinary").write_bytes(b"x")
    assert (tmp_path / "a.bin").stat().st_mode == (tmp_path / "ordinary").stat().st_mode


def test_a_failing_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomically(target, "a lone surrogate \ud800 cannot be UTF-8")
    with pytest.raises(TypeError):
        write_bytes_atomically(target, "not bytes")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_exception_inside_the_block_leaves_nothing(tmp_path, error):
    target = tmp_path / "video.mp4"
    with pytest.raises(error):
        with TemporaryBeside(target, suffix=".part.mp4") as temporary:
            assert temporary.parent == tmp_path and temporary.name.endswith(".part.mp4")
            temporary.write_bytes(b"half a video")
            raise error()
    assert list(tmp_path.iterdir()) == []


def test_an_oserror_inside_the_block_is_a_voodoo_error_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.bvh"
    target.write_text("old")
    with pytest.raises(VoodooError, match="cannot write .*a.bvh: No space left"):
        with TemporaryBeside(target) as temporary:
            temporary.write_text("new")
            raise OSError(28, os.strerror(28))
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bvh"]


def test_the_block_renames_into_place_only_at_its_end(tmp_path):
    target = tmp_path / "tracks.mcap"
    with TemporaryBeside(target) as temporary:
        temporary.write_bytes(b"content")
        assert not target.exists() and temporary.name.startswith(".tracks.mcap.")
    assert target.read_bytes() == b"content" and not temporary.exists()


def test_temporaries_of_one_target_do_not_collide(tmp_path):
    first, second = TemporaryBeside(tmp_path / "a"), TemporaryBeside(tmp_path / "a")
    assert first.path != second.path and first.path.exists() and second.path.exists()
    first.discard()
    second.discard()
    second.discard()  # gone already: nothing happens
    assert list(tmp_path.iterdir()) == []


def test_a_missing_folder_is_a_voodoo_error_unless_it_may_be_made(tmp_path):
    target = tmp_path / "missing" / "report.md"
    with pytest.raises(VoodooError, match="cannot write .*missing/report.md"):
        write_text_atomically(target, "x")
    assert list(tmp_path.iterdir()) == []
    write_text_atomically(target, "x", make_folder=True)
    assert target.read_text() == "x"


def test_an_unwritable_path_is_a_one_line_voodoo_error(tmp_path):
    (tmp_path / "a_file").write_text("")
    for target, make_folder in [(tmp_path / "a_file" / "x.png", False),
                                (tmp_path / "a_file" / "sub" / "x.png", True)]:
        with pytest.raises(VoodooError) as info:
            write_bytes_atomically(target, b"x", make_folder=make_folder)
        assert str(target) in str(info.value) and "\n" not in str(info.value)
    # a folder where the file should go: the rename fails, the temporary is removed
    (tmp_path / "a_folder").mkdir()
    with pytest.raises(VoodooError, match="cannot write .*a_folder"):
        write_bytes_atomically(tmp_path / "a_folder", b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "a_folder"]
    assert list((tmp_path / "a_folder").iterdir()) == []
