"""Every public class, function and method of the package has a docstring (read with ast)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "motioncue"


def undocumented(root: Path = SRC) -> list[str]:
    out = []
    for p in sorted(root.rglob("*.py")):
        tree = ast.parse(p.read_text(), str(p))

        def visit(node, prefix=""):
            for n in ast.iter_child_nodes(node):
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not n.name.startswith("_"):
                    if not ast.get_docstring(n):
                        out.append(f"{p.relative_to(root)}:{n.lineno} {prefix}{n.name}")
                    if isinstance(n, ast.ClassDef):
                        visit(n, f"{prefix}{n.name}.")

        visit(tree)
    return out


def test_every_public_definition_has_a_docstring():
    assert undocumented() == []


def test_the_check_sees_a_missing_docstring(tmp_path):
    (tmp_path / "m.py").write_text('def documented():\n    """Yes."""\n\n\nclass Bare:\n    def method(self):\n        pass\n')
    assert undocumented(tmp_path) == ["m.py:5 Bare", "m.py:6 Bare.method"]
