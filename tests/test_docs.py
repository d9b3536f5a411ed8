"""The documentation site (mkdocs.yml, docs/) and the docstrings of the public API.

* ``mkdocs build --strict`` succeeds: a broken link, a missing anchor, a page left out
  of the navigation or a docstring that mkdocstrings cannot read fails it; the tutorial
  notebooks' links, which mkdocs does not check, reach their pages and anchors;
* the configuration reference, generated from ``paper.toml`` and the schema, lists every
  key of ``paper.toml`` with its unit, allowed values and MODEL.md section, on the
  generated page and on the built site;
* every public function and class of the documented packages (their ``__all__``) has a
  NumPy-style docstring that documents each of its parameters, and a Returns section
  when it returns a value; the checker itself is shown to fail on bad docstrings.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import logging
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAPER_TOML = ROOT / "src" / "squidflow" / "presets" / "paper.toml"

#: The packages of the API reference (docs/reference/), each documented through its __all__.
PACKAGES = ("squidflow", "squidflow.config", "squidflow.mrs", "squidflow.mrs3d", "squidflow.flow3d", "squidflow.fields",
            "squidflow.transport", "squidflow.transport3d", "squidflow.study")


# --------------------------------------------------------------------------- the site
@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built once with --strict into a temporary folder."""
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    problems = [line for line in proc.stderr.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert proc.returncode == 0 and not problems, "mkdocs build --strict failed:\n" + (
        "\n".join(problems) or proc.stderr[-4000:])
    return out


def _paper_keys() -> list[str]:
    """The keys of paper.toml and those its geometry file declares: every key of the preset."""
    from squidflow import config

    tree = tomllib.loads(PAPER_TOML.read_text(encoding="utf-8"))
    declared = config.geometry_parameters(tree["geometry"]["file"])
    return [f"{section}.{key}" for part in (tree, declared) for section, keys in part.items() for key in keys]


def _generator():
    spec = importlib.util.spec_from_file_location("gen_config_reference", DOCS / "gen_config_reference.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_site_builds_strict_with_every_page(site):
    for page in ("index.html", "reference/configuration/index.html", "tutorials/index.html",
                 *(f"reference/{name}/index.html" for name in ("squidflow", "config", "mrs", "mrs3d",
                                                                "fields", "transport", "study"))):
        assert (site / page).is_file(), f"{page} missing from the built site"
    # every Markdown page of docs/ became a page of the site (the nav check of --strict
    # covers pages left out of the navigation; this covers pages the build skipped)
    for md in DOCS.rglob("*.md"):
        rel = md.relative_to(DOCS).with_suffix("")
        html = site / (rel.parent if rel.name == "index" else rel) / "index.html"
        assert html.is_file(), f"docs/{md.relative_to(DOCS)} was not built"


def test_tutorial_links_point_at_pages(site):
    """A tutorial's links to other pages' sources (``../study.md#a``, ``02-open-study.ipynb``) reach those
    pages and their anchors on the site (docs/hooks.py rewrites them; mkdocs-jupyter leaves them as written)."""
    notebooks = sorted((DOCS / "tutorials").glob("*.ipynb"))
    assert notebooks
    for nb in notebooks:
        page = site / "tutorials" / nb.stem / "index.html"
        html = page.read_text(encoding="utf-8")
        raw = re.findall(r'href="(?![a-z][a-z0-9+.-]*:|/|#)([^"#?]+\.(?:md|ipynb)(?:#[^"]*)?)"', html)
        assert not raw, f"{nb.name}: links to page sources left on the site: {raw}"
        for path, anchor in re.findall(r'href="((?:\.\./)+[^"#]*)(?:#([^"]+))?"', html):
            target = (page.parent / path).resolve()
            target = target / "index.html" if target.is_dir() else target
            assert target.is_file(), f"{nb.name}: {path} is not a page of the site"
            if anchor:
                assert f'id="{anchor}"' in target.read_text(encoding="utf-8"), f"{nb.name}: no #{anchor} in {path}"


def test_api_reference_shows_every_public_name(site):
    for package in PACKAGES:
        page = "squidflow" if package == "squidflow" else package.split(".", 1)[1]
        html = (site / "reference" / page / "index.html").read_text(encoding="utf-8")
        module = importlib.import_module(package)
        for name in (n for n in module.__all__ if not n.startswith("_")):  # not __version__
            assert f'id="{package}.{name}"' in html, f"{package}.{name} is not on reference/{page}"


def test_config_reference_lists_every_key_of_paper_toml(site):
    from squidflow import config

    text = _generator().render()
    rows = {m["key"]: m["row"] for m in re.finditer(r"^\| `(?P<key>[\w.]+)` \|(?P<row>.*)$", text, re.M)}
    html = (site / "reference" / "configuration" / "index.html").read_text(encoding="utf-8")
    keys = _paper_keys()
    assert sorted(keys) == sorted(config.load_config("paper")), "paper.toml and its geometry file: not every key"
    for dotted in keys:
        assert dotted in rows, f"{dotted} (paper.toml or its geometry file) is missing from the configuration reference"
        section, key = dotted.split(".")
        cells = [c.strip() for c in rows[dotted].split(" | ")]
        default, unit, allowed, ref, meaning = cells[0], cells[1], cells[2], cells[3], cells[4].rstrip(" |")
        assert default.startswith("`") and unit, (dotted, cells)
        assert ref == (config.model_reference(dotted) or "—"), (dotted, cells)
        assert meaning, f"{dotted}: no meaning (write it as the key's comment in paper.toml or the geometry file)"
        if key in config.SCHEMA[section]:  # squidflow's own key: unit and range from the schema
            spec = config.SCHEMA[section][key]
            assert unit == (spec.unit or "—") and allowed == spec.allowed().replace("|", "\\|"), (dotted, cells)
        assert f"<code>{dotted}</code>" in html, f"{dotted} is missing from the built configuration reference"


def test_every_schema_key_names_its_model_section():
    from squidflow import config

    for section, specs in config.SCHEMA.items():
        assert section in config.SECTION_REFS, f"[{section}] has no MODEL.md section in SECTION_REFS"
        for key in specs:
            ref = config.model_reference(f"{section}.{key}")
            assert ref == "" or re.fullmatch(r"§\d+[^,]*(, §\d+[^,]*)*", ref), (section, key, ref)


def test_preset_comments_parser():
    text = textwrap.dedent('''\
        # header
        name = "n"
        text = """two lines, \\
        w = 1 is not a key"""
        [a]                 # note of a
        # more about a
        x = 1               # x's comment
        # before y
        y = [
          1, 2,
        ]
        [parameters.b]
        z = "q"
        [[walls]]
        v = 2               # a key of an array table
        [c]
        u = 3               # µm, u's comment
    ''')
    gen = _generator()
    header, sections = gen.preset_comments(text)
    assert header == "header"
    assert sections["a"].note == "note of a\n\nmore about a"
    assert sections["a"].keys == {"x": "x's comment", "y": "before y"}
    assert sections["parameters.b"].keys == {"z": ""}
    assert set(sections) == {"a", "parameters.b", "c"} and sections["c"].keys == {"u": "µm, u's comment"}
    assert gen.file_unit("u", "µm, u's comment") == "µm" and gen.file_unit("a_deg", "") == "°"
    assert gen.file_unit("r", "R_eff / R") == ""


# --------------------------------------------------------------------------- docstrings
_SECTION_NAMES = {"parameters": "params", "other parameters": "params", "attributes": "attrs",
                  "returns": "returns", "yields": "returns"}


def _sections(doc: str) -> dict[str, set[str] | bool]:
    """Names documented in a NumPy docstring's Parameters/Attributes sections, and whether it has Returns."""
    from griffe import Docstring

    logging.getLogger("griffe").setLevel(logging.ERROR)  # a docstring alone has no annotations to check
    found: dict[str, set[str] | bool] = {"params": set(), "attrs": set(), "returns": False}
    for section in Docstring(inspect.cleandoc(doc)).parse("numpy"):
        kind = _SECTION_NAMES.get(section.kind.value)
        if kind == "returns":
            found["returns"] = True
        elif kind:
            found[kind] |= {p.name.lstrip("*") for p in section.value}
    return found


def _own_doc(obj) -> str:
    if inspect.isclass(obj):
        doc = vars(obj).get("__doc__") or ""
        # dataclasses and named tuples write "Name(field, ...)" when the class has none
        return "" if doc.startswith(f"{obj.__name__}(") else doc
    return getattr(obj, "__doc__", None) or ""


def _parameters(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):  # classes without an introspectable __init__ (exceptions)
        return []
    return [name for name, p in sig.parameters.items()
            if name not in ("self", "cls") and not name.startswith("_")]


def _returns_value(func) -> bool:
    """Whether a function returns something: by its annotation, else by its source."""
    try:
        annotation = inspect.signature(func).return_annotation
    except (TypeError, ValueError):
        annotation = inspect.Signature.empty
    if annotation is None or annotation == "None":
        return False
    if annotation is not inspect.Signature.empty:
        return True
    tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    body = tree.body[0]
    nested = {n for node in ast.walk(body) if node is not body and isinstance(node, (ast.FunctionDef, ast.Lambda))
              for n in ast.walk(node)}
    return any(isinstance(n, (ast.Yield, ast.YieldFrom)) or (isinstance(n, ast.Return) and n.value is not None)
               for n in ast.walk(body) if n not in nested)


def _members(cls):
    """The public methods and properties a class defines itself."""
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if inspect.isfunction(value) or isinstance(value, property):
            yield name, value


def _base_docs(cls) -> set[str]:
    """Names documented by the squidflow classes a class derives from (a subclass need not repeat them)."""
    names: set[str] = set()
    for base in cls.__mro__[1:]:
        if base.__module__.startswith("squidflow") and (doc := _own_doc(base)):
            found = _sections(doc)
            names |= found["params"] | found["attrs"]
    return names


def docstring_problems(name: str, obj) -> list[str]:
    """What is missing from the docstrings of one public function or class (and its methods)."""
    obj = getattr(obj, "py_func", obj)  # a compiled (numba) function: its Python source
    doc = _own_doc(obj)
    if not doc.strip():
        return [f"{name}: no docstring"]
    found = _sections(doc)
    problems = []
    params = _parameters(obj)
    if inspect.isclass(obj):
        documented = found["params"] | found["attrs"] | _base_docs(obj)
        if found["params"] - set(params):
            problems.append(f"{name}: documents parameters it does not take: {sorted(found['params'] - set(params))}")
        problems += [f"{name}: parameter {p!r} not documented" for p in params if p not in documented]
        for attr, member in _members(obj):
            if isinstance(member, property):
                if not (member.__doc__ or "").strip():
                    problems.append(f"{name}.{attr}: no docstring")
            else:
                problems += docstring_problems(f"{name}.{attr}", member)
        return problems
    problems += [f"{name}: parameter {p!r} not documented" for p in params if p not in found["params"]]
    if found["params"] - set(params):
        problems.append(f"{name}: documents parameters it does not take: {sorted(found['params'] - set(params))}")
    if _returns_value(obj) and not found["returns"]:
        problems.append(f"{name}: returns a value but has no Returns section")
    return problems


def _public_api():
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isclass(obj) or callable(obj):
                yield f"{package}.{name}", obj


def test_public_api_is_documented():
    problems = [p for name, obj in _public_api() for p in docstring_problems(name, obj)]
    assert not problems, "docstrings to complete:\n" + "\n".join(problems)


def test_docstring_check_fails_on_bad_docstrings():
    def undocumented(x):
        return x

    def partly(x, y):
        """Sum.

        Parameters
        ----------
        x : float
            First, µm.

        Returns
        -------
        float
        """
        return x + y

    def no_returns(x):
        """Double.

        Parameters
        ----------
        x : float
            A value.
        """
        return 2 * x

    def stray(x):
        """Nothing.

        Parameters
        ----------
        x : float
            A value.
        z : float
            Not a parameter.
        """

    class Record:
        """A record.

        Parameters
        ----------
        a : int
            Documented.
        """

        def __init__(self, a, b):
            self.a, self.b = a, b

        def method(self):
            return self.a

    assert docstring_problems("undocumented", undocumented) == ["undocumented: no docstring"]
    assert docstring_problems("partly", partly) == ["partly: parameter 'y' not documented"]
    assert docstring_problems("no_returns", no_returns) == ["no_returns: returns a value but has no Returns section"]
    assert docstring_problems("stray", stray) == ["stray: documents parameters it does not take: ['z']"]
    assert docstring_problems("Record", Record) == ["Record: parameter 'b' not documented",
                                                    "Record.method: no docstring"]
