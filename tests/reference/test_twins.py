"""Twin coverage: every JAX module with a NumPy twin exposes the same names with the same signatures.

The contract is `__all__` (docs/conventions.md): for each pair in TWINS, both modules list the same
names; each function has the same parameters (names, kinds, defaults; annotations are not compared,
they name jax.Array on one side and np.ndarray on the other); each NamedTuple has the same fields
and field defaults. Pure imports and `inspect`, no JAX computation, so this file runs in about a second.
"""
from __future__ import annotations

import importlib
import inspect
import pathlib

import pytest

import jaxstaple

# (JAX module, NumPy twin) for every twinned module of the package.
TWINS = [
    ("jaxstaple.core.subwindow", "jaxstaple.reference.subwindow"),
    ("jaxstaple.core.dcf", "jaxstaple.reference.dcf"),
    ("jaxstaple.core.bacf", "jaxstaple.reference.bacf"),
    ("jaxstaple.core.scale", "jaxstaple.reference.scale"),
    ("jaxstaple.core.tracker", "jaxstaple.reference.tracker"),
    ("jaxstaple.core.features.histogram", "jaxstaple.reference.features.histogram"),
    ("jaxstaple.core.features.translation", "jaxstaple.reference.features.translation"),
    ("jaxstaple.core.features.fhog", "jaxstaple.reference.features.fhog"),
    ("jaxstaple.core.features.color_names", "jaxstaple.reference.features.color_names"),
    ("jaxstaple.core.features.template", "jaxstaple.reference.features.template"),
    ("jaxstaple.core.redetect", "jaxstaple.reference.redetect"),
    ("jaxstaple.core.confidence", "jaxstaple.reference.confidence"),
    ("jaxstaple.core.fusion", "jaxstaple.reference.fusion"),
    ("jaxstaple.core.mfo", "jaxstaple.reference.mfo"),
]
_IDS = [jax_name.removeprefix("jaxstaple.") for jax_name, _ in TWINS]


def _is_namedtuple(obj) -> bool:
    return isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields")


def _parameters(obj):
    """(name, kind, default) of every parameter: what callers depend on."""
    return [(p.name, p.kind, p.default) for p in inspect.signature(obj).parameters.values()]


def test_table_lists_every_twin_file():
    """A twin file missing from TWINS would silently escape every check below."""
    package_root = pathlib.Path(jaxstaple.__file__).parent
    reference_root = package_root / "reference"
    on_disk = {
        "jaxstaple.reference." + ".".join(path.relative_to(reference_root).with_suffix("").parts)
        for path in reference_root.rglob("*.py") if path.name != "__init__.py"
    }
    assert on_disk == {ref for _, ref in TWINS}


@pytest.mark.parametrize("jax_name, ref_name", TWINS, ids=_IDS)
def test_same_public_names(jax_name, ref_name):
    jax_module, ref_module = importlib.import_module(jax_name), importlib.import_module(ref_name)
    assert len(set(jax_module.__all__)) == len(jax_module.__all__), f"{jax_name}.__all__ has duplicates"
    missing = [n for n in jax_module.__all__ if not hasattr(ref_module, n)]
    assert not missing, f"{ref_name} has no twin of {missing}"
    assert sorted(ref_module.__all__) == sorted(jax_module.__all__), (
        f"{ref_name}.__all__ differs from {jax_name}.__all__: the twin is one-to-one by name")


@pytest.mark.parametrize("jax_name, ref_name", TWINS, ids=_IDS)
def test_same_signatures(jax_name, ref_name):
    jax_module, ref_module = importlib.import_module(jax_name), importlib.import_module(ref_name)
    for name in jax_module.__all__:
        jax_obj, ref_obj = getattr(jax_module, name), getattr(ref_module, name)
        if jax_obj is ref_obj:   # shared static helper (e.g. MFOStatic from jaxstaple.core.schedules)
            continue
        if _is_namedtuple(jax_obj):
            assert _is_namedtuple(ref_obj), f"{ref_name}.{name} is not a NamedTuple"
            assert ref_obj._fields == jax_obj._fields, f"{name}: fields differ"
            assert ref_obj._field_defaults == jax_obj._field_defaults, f"{name}: field defaults differ"
        elif callable(jax_obj):
            assert callable(ref_obj), f"{ref_name}.{name} is not callable"
            assert _parameters(ref_obj) == _parameters(jax_obj), (
                f"{name}: {inspect.signature(ref_obj)} (twin) != {inspect.signature(jax_obj)} (JAX)")
        else:
            assert type(ref_obj) is type(jax_obj), f"{name}: {type(ref_obj)} (twin) != {type(jax_obj)} (JAX)"


@pytest.mark.parametrize("pair", TWINS, ids=_IDS)
def test_public_functions_are_in_all(pair):
    """A public function or class defined in a twinned module (either side) but absent from its `__all__`
    would have no twin and no signature check. Host-only helpers with no twin are private or live in a
    module of their own that is not twinned (e.g. the Color Names table loader,
    `jaxstaple.core.features.color_names_table`)."""
    for name in pair:
        module = importlib.import_module(name)
        undeclared = [attr for attr, obj in vars(module).items()
                      if not attr.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
                      and obj.__module__ == module.__name__ and attr not in module.__all__]
        assert not undeclared, f"{name}: public but not in __all__ (so not twinned): {undeclared}"
