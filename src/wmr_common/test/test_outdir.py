"""The output folder check (wmr_common.outdir): what it refuses, in one line naming the folder, and
that it leaves the file system as it found it."""
import os

import pytest

from wmr_common.outdir import OutputDirError, check_output_dir


def test_a_new_folder_several_levels_deep_is_accepted_and_not_left_behind(tmp_path):
    target = tmp_path / 'a' / 'b' / 'c'
    check_output_dir(str(target), empty=True)
    assert list(tmp_path.iterdir()) == []  # what it created to probe, it removed


def test_an_empty_or_holding_folder(tmp_path):
    check_output_dir(str(tmp_path), empty=True)
    (tmp_path / 'report.md').write_text('old\n')
    check_output_dir(str(tmp_path), empty=False)
    with pytest.raises(OutputDirError, match=r'^--out .*: the folder is not empty \(1 entry: '
                       r'report\.md\); give a new or empty folder$'):
        check_output_dir(str(tmp_path), empty=True)
    for name in ('b', 'c', 'd'):
        (tmp_path / name).mkdir()
    with pytest.raises(OutputDirError, match=r'\(4 entries: b, c, d, \.\.\.\)'):
        check_output_dir(str(tmp_path), empty=True, what='report folder')
    assert sorted(os.listdir(tmp_path)) == ['b', 'c', 'd', 'report.md']  # untouched


def test_a_file_or_a_path_under_a_file(tmp_path):
    (tmp_path / 'file').write_text('x\n')
    with pytest.raises(OutputDirError, match=r'file: exists and is not a folder$'):
        check_output_dir(str(tmp_path / 'file'), empty=False)
    with pytest.raises(OutputDirError, match=rf'cannot create the folder \({tmp_path / "file"} is a '
                       'file, not a folder\\)'):
        check_output_dir(str(tmp_path / 'file' / 'x' / 'y'), empty=True)


@pytest.mark.skipif(not os.path.isdir('/proc/self'), reason='needs /proc')
def test_a_folder_the_file_system_refuses():
    """/proc takes no new folder, even from root (permissions alone refuse nothing to root)."""
    with pytest.raises(OutputDirError, match=r'^--out /proc/wmr-out/run: cannot create the folder '
                       r'\(No such file or directory: /proc/wmr-out\)$'):
        check_output_dir('/proc/wmr-out/run', empty=True)
