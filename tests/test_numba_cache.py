"""numba's cache folder follows the whole source (devices.numba_cache)."""

import os
import time

from devices import numba_cache


def tree(tmp_path):
    root = tmp_path / "src"
    for package in numba_cache.PACKAGES:
        (root / package).mkdir(parents=True)
        (root / package / "a.py").write_text("x = 1\n")
    return root


def test_any_change_to_any_source_file_names_a_new_folder(tmp_path):
    root = tree(tmp_path)
    first = numba_cache.source_key(root)
    assert numba_cache.source_key(root) == first  # stable
    path = root / "hil" / "a.py"
    path.write_text("x = 22\n")  # the size changes
    second = numba_cache.source_key(root)
    assert second != first
    os.utime(path, ns=(1, 1))  # only the time changes
    assert numba_cache.source_key(root) not in (first, second)
    (root / "devices" / "b.py").write_text("")  # a new file
    assert numba_cache.source_key(root) != second


def test_configure_points_numba_at_a_folder_of_this_location_and_source(tmp_path, monkeypatch):
    import numba

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)  # both restored afterwards
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    home = tmp_path / "cache"
    root = tree(tmp_path)
    folder = numba_cache.configure(root, home)
    assert folder.name == f"{numba_cache.location_key(root)}-{numba_cache.source_key(root)}"
    assert folder.parent == home and folder.is_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == str(folder)
    assert numba.config.CACHE_DIR == str(folder)
    monkeypatch.delenv("NUMBA_CACHE_DIR")  # as the next process finds it
    assert numba_cache.configure(root, home) == folder  # the same source, the same folder


def test_the_same_source_in_two_places_gets_two_folders(tmp_path):
    a, b = tree(tmp_path / "a"), tree(tmp_path / "b")
    for path in (a, b):  # byte for byte, time for time the same files
        for f in path.rglob("*.py"):
            os.utime(f, ns=(1, 1))
    assert numba_cache.source_key(a) == numba_cache.source_key(b)
    assert numba_cache.folder_name(a) != numba_cache.folder_name(b)
    assert numba_cache.location_key(a) == numba_cache.location_key(tmp_path / "a" / "." / "src")


def test_each_checkout_prunes_its_own_folders_and_never_anothers(tmp_path, monkeypatch):
    import numba

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    home = tmp_path / "cache"
    a, b = tree(tmp_path / "a"), tree(tmp_path / "b")
    now = time.time()

    def made(name: str, days_unused: float) -> str:
        folder = home / name
        folder.mkdir(parents=True)
        os.utime(folder, (now - days_unused * 86400,) * 2)
        return name

    many = numba_cache.KEEP + 3
    a_old = [made(f"{numba_cache.location_key(a)}-old{k}", k) for k in range(many)]  # newest first
    b_old = [made(f"{numba_cache.location_key(b)}-old{k}", k) for k in range(many)]
    b_gone = made(f"{numba_cache.location_key(b)}-gone", 31)  # unused a month: a checkout deleted
    recent_unnamed = made("0123456789abcdef", 1)  # the naming before locations
    stale_unnamed = made("fedcba9876543210", 40)

    def names(prefix: str = "") -> set[str]:
        return {p.name for p in home.iterdir() if p.name.startswith(prefix)}

    folder_a = numba_cache.configure(a, home)
    assert names(numba_cache.location_key(a)) == {folder_a.name, *a_old[: numba_cache.KEEP]}
    assert names(numba_cache.location_key(b)) == set(b_old)  # every one of b's, however many
    assert recent_unnamed in names() and stale_unnamed not in names() and b_gone not in names()

    monkeypatch.delenv("NUMBA_CACHE_DIR")  # another process, another checkout
    folder_b = numba_cache.configure(b, home)
    assert names(numba_cache.location_key(b)) == {folder_b.name, *b_old[: numba_cache.KEEP]}
    assert names(numba_cache.location_key(a)) == {folder_a.name, *a_old[: numba_cache.KEEP]}
    # a's source changes: its new folder joins its own, the oldest of which goes; b's stay
    (a / "hil" / "a.py").write_text("x = 333\n")
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    folder_a2 = numba_cache.configure(a, home)
    assert folder_a2 != folder_a
    assert names(numba_cache.location_key(a)) == {
        folder_a2.name,
        folder_a.name,
        *a_old[: numba_cache.KEEP - 1],
    }
    assert names(numba_cache.location_key(b)) == {folder_b.name, *b_old[: numba_cache.KEEP]}


def test_a_folder_the_user_chose_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert numba_cache.configure(tree(tmp_path), tmp_path / "cache") is None
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
    assert not (tmp_path / "cache").exists()
