"""The one Taichi initialisation: its settings and what it changes in Taichi's front end."""

import pytest
import taichi as ti

from tmps import backend
from tmps.errors import BackendError


def test_a_kernel_error_still_names_its_file_line_and_text():
    """Outside debug mode the front end keeps a statement's position as file, line, function and
    the line's text (``backend._lean_positions``, for start-up speed): a user's kernel error must
    still point at the line."""
    f = ti.field(float, 4)

    @ti.kernel
    def broken():
        for i in range(4):
            f[i] = not_defined_anywhere + 1.0  # noqa: F821

    with pytest.raises(Exception) as err:
        broken()
    msg = str(err.value)
    src = open(__file__).read().splitlines()
    line = next(k + 1 for k, text in enumerate(src) if "not_defined_anywhere + 1.0  # noqa" in text)
    assert f'File "{__file__}", line {line}, in broken' in msg, msg
    assert "not_defined_anywhere + 1.0" in msg, msg  # the line's own text
    assert "not_defined_anywhere" in msg.splitlines()[-1], msg  # and Taichi's own reason


def test_the_lean_positions_apply_to_the_pinned_taichi():
    """pyproject pins the Taichi whose front end ``_lean_positions`` was written against; a newer one
    must be read again before the replacement is trusted (it then returns False and changes nothing)."""
    assert ti.__version__[:2] == (1, 7)
    assert backend._lean_positions()


def test_a_second_init_must_agree_with_the_first():
    now = backend.current()
    other = "f32" if now["precision"] == "f64" else "f64"
    with pytest.raises(BackendError, match="already initialised"):
        backend.init(now["arch"], other)
    with pytest.raises(BackendError, match="allowed: cpu, cuda"):
        backend.init("vulkan")
