"""Tests of pwb.env: pointing drjit at LLVM 19 and importing Mitsuba safely."""

from __future__ import annotations

import os

import pytest

from pwb import env
from pwb.errors import PwbError


@pytest.fixture
def no_llvm_var(monkeypatch):
    """DRJIT_LIBLLVM_PATH unset for the test and restored afterwards (setenv records it)."""
    monkeypatch.setenv(env.LLVM_ENV_VAR, "placeholder")
    monkeypatch.delenv(env.LLVM_ENV_VAR)


def test_configure_llvm_sets_the_variable_when_the_file_exists(tmp_path, no_llvm_var):
    lib = tmp_path / "libLLVM.so.19.1"
    lib.write_bytes(b"")
    assert env.configure_llvm(lib) == str(lib)
    assert os.environ[env.LLVM_ENV_VAR] == str(lib)
    assert env.configure_llvm(lib) == str(lib)  # idempotent


def test_configure_llvm_leaves_a_chosen_library_alone(tmp_path, monkeypatch):
    lib = tmp_path / "libLLVM.so.19.1"
    lib.write_bytes(b"")
    monkeypatch.setenv(env.LLVM_ENV_VAR, "/opt/llvm/libLLVM.so")
    assert env.configure_llvm(lib) == "/opt/llvm/libLLVM.so"
    assert os.environ[env.LLVM_ENV_VAR] == "/opt/llvm/libLLVM.so"


def test_configure_llvm_without_the_file_returns_none(tmp_path, no_llvm_var):
    assert env.configure_llvm(tmp_path / "missing.so") is None
    assert env.LLVM_ENV_VAR not in os.environ


@pytest.mark.skipif(not os.path.isfile(env.LLVM19_PATH), reason="libllvm19 not installed")
def test_configure_llvm_finds_the_system_llvm19(no_llvm_var):
    assert env.configure_llvm() == env.LLVM19_PATH
    assert os.environ[env.LLVM_ENV_VAR] == env.LLVM19_PATH


def test_import_mitsuba_refuses_without_llvm19(tmp_path, monkeypatch, no_llvm_var):
    # Without LLVM 19 drjit would abort the interpreter; the error must come first.
    monkeypatch.setattr(env, "LLVM19_PATH", str(tmp_path / "missing.so"))
    with pytest.raises(PwbError, match="libllvm19"):
        env.import_mitsuba()


@pytest.mark.skipif(not os.path.isfile(env.LLVM19_PATH), reason="libllvm19 not installed")
def test_import_mitsuba_sets_the_variant():
    mi = env.import_mitsuba()
    assert mi.variant() == env.MITSUBA_VARIANT


@pytest.mark.skipif(not os.path.isfile(env.LLVM19_PATH), reason="libllvm19 not installed")
def test_import_mitsuba_unknown_variant_is_a_pwb_error():
    with pytest.raises(PwbError, match="llvm_ad_mono"):  # the message lists what exists
        env.import_mitsuba("llvm_no_such_variant")
