"""``write_text_once``, as the kernel cache writes its generated sources: whole, once, whoever
writes first."""

from __future__ import annotations

import threading

from trirotor.files import write_text_once


def test_concurrent_writers_leave_one_whole_source_and_no_temporary_file(tmp_path):
    """Eight writers of different 1 MB texts at once (as processes generating the same module
    from an empty cache): the file is one of the texts, whole, and is never replaced after."""
    path = tmp_path / "kernels" / "module.py"
    texts = [f"# writer {k}\n" + "x = 1\n" * 170_000 for k in range(8)]
    start = threading.Barrier(len(texts))
    created: list[bool] = []

    def write(text: str) -> None:
        start.wait()
        created.append(write_text_once(path, text))

    threads = [threading.Thread(target=write, args=(t,)) for t in texts]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    first = path.read_text()
    assert first in texts and sorted(created) == [False] * 7 + [True]
    assert not write_text_once(path, "# a later writer\n")
    assert path.read_text() == first
    assert [p.name for p in path.parent.iterdir()] == ["module.py"]
