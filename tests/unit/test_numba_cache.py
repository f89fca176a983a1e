"""The numba cache folder is keyed by every source of the packages, not only a kernel's own."""

import os
import subprocess
import sys

from ga_drive_env.numba_cache import default_cache_dir, source_key


def _tree(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "pkg"


def test_the_key_changes_with_any_source_file_and_only_then(tmp_path):
    files = {"pkg/kernels/step.py": "from pkg.state import IX_Y\n", "pkg/state.py": "IX_Y = 1\n",
             "pkg/data/notes.txt": "not a source"}
    key = source_key([_tree(tmp_path / "a", files)])
    assert source_key([_tree(tmp_path / "b", files)]) == key  # where the tree lies is no part
    # a constant that a kernel in another file freezes: numba's own index would not notice
    assert source_key([_tree(tmp_path / "c", {**files, "pkg/state.py": "IX_Y = 2\n"})]) != key
    assert source_key([_tree(tmp_path / "d", {**files, "pkg/extra.py": ""})]) != key
    moved = {"pkg/step.py" if k == "pkg/kernels/step.py" else k: v for k, v in files.items()}
    assert source_key([_tree(tmp_path / "e", moved)]) != key
    assert source_key([_tree(tmp_path / "f", {**files, "pkg/data/notes.txt": "x"})]) == key


def test_importing_the_env_points_the_kernels_at_the_keyed_folder():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = ("import numba; from ga_drive_env.kernels import tire; "
            "print(numba.config.CACHE_DIR); print(tire.lateral_force._cache._cache_path)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0] == str(default_cache_dir())
    assert out[1].startswith(out[0])
