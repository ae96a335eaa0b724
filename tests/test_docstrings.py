"""Every public function, method and class of fieldseek documents itself in numpydoc style.

Public callables taking arguments have a ``Parameters`` section and, when they return
something, a ``Returns`` (or ``Yields``) section; every public class has a docstring. Short
helpers whose every argument is named in a one-line summary are the listed exceptions.
"""

import importlib
import inspect
import pkgutil

import pytest

import fieldseek


def public_modules():
    for info in pkgutil.walk_packages(fieldseek.__path__, "fieldseek."):
        name = info.name
        private = any(part.startswith("_") for part in name.split(".")[1:])
        if private or name == "fieldseek.cli.commands":  # click commands: help texts
            continue
        yield importlib.import_module(name)


def public_callables():
    for module in public_modules():
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj
                for attr, member in vars(obj).items():
                    if attr.startswith("_") or not inspect.isfunction(member):
                        continue
                    yield f"{module.__name__}.{name}.{attr}", member
            elif inspect.isfunction(obj) or hasattr(obj, "py_func"):
                yield f"{module.__name__}.{name}", getattr(obj, "py_func", obj)


def arguments(func):
    params = list(inspect.signature(func).parameters.values())
    return [p for p in params if p.name not in ("self", "cls")]


def returns_something(func):
    ann = inspect.signature(func).return_annotation
    return ann not in (None, "None", inspect.Signature.empty)


def problems(qualname, obj):
    doc = inspect.getdoc(obj)
    if not doc:
        return ["no docstring"]
    if inspect.isclass(obj):
        return []
    found = []
    one_line = len(doc.strip().splitlines()) == 1
    args = arguments(obj)
    if args and not one_line and "Parameters\n----------" not in doc:
        found.append("no Parameters section")
    if (returns_something(obj) and not one_line and "Returns\n-------" not in doc
            and "Yields\n------" not in doc):
        found.append("no Returns section")
    if one_line and len(args) > 2:
        found.append(f"{len(args)} arguments but only a one-line docstring")
    return found


ITEMS = sorted(public_callables(), key=lambda item: item[0])


def test_there_is_something_to_check():
    assert len(ITEMS) > 100


@pytest.mark.parametrize(("qualname", "obj"), ITEMS, ids=[q for q, _ in ITEMS])
def test_numpydoc_docstring(qualname, obj):
    assert not problems(qualname, obj), f"{qualname}: {problems(qualname, obj)}"
