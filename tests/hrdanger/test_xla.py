"""The XLA vector-width setting (``hrdanger.xla``)."""

import pytest

from hrdanger import xla


def test_cpu_flags_are_read_from_cpuinfo(tmp_path):
    with_avx = tmp_path / "avx512"
    with_avx.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f avx512dq\n")
    without = tmp_path / "avx2"
    without.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512_fake\n")
    assert xla.cpu_has_avx512(str(with_avx))
    assert not xla.cpu_has_avx512(str(without))
    assert not xla.cpu_has_avx512(str(tmp_path / "missing"))


def test_a_width_the_user_set_stands(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_prefer_vector_width=256")
    assert not xla.use_wide_vectors()
    assert not xla.wide_vectors_on()
    monkeypatch.setenv("XLA_FLAGS", "--foo --xla_cpu_prefer_vector_width=512")
    assert xla.use_wide_vectors() and xla.wide_vectors_on()


def test_after_the_backend_started_it_warns_and_changes_nothing(monkeypatch):
    import jax.numpy as jnp

    jnp.ones(2).block_until_ready()  # the backend is up in this process
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    monkeypatch.setattr(xla, "cpu_has_avx512", lambda: True)
    with pytest.warns(UserWarning, match="backend has already started"):
        assert not xla.use_wide_vectors()
    assert "vector_width" not in xla.os.environ["XLA_FLAGS"]
