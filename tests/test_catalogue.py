"""tests/catalogue.py is the one list of test plants: it and tests/plants/ agree."""

import re
import subprocess
import tomllib

from .catalogue import DESIGN_PLANTS, DIR, PLANTS
from .conftest import ROOT


def test_every_plant_file_is_listed_once():
    files = sorted(str(p.relative_to(DIR)) for p in [*DIR.glob("*.toml"), *DIR.glob("sim/*.toml")])
    listed = [p.file for p in PLANTS]
    assert len(listed) == len(set(listed)), [f for f in listed if listed.count(f) > 1]
    assert sorted(listed) == files, (set(files) - set(listed), set(listed) - set(files))


def test_no_plant_is_there_twice_under_another_name():
    # the model's name says which physical plant it is: one file per name
    titles = [p.title for p in PLANTS]
    assert len(titles) == len(set(titles)), sorted(t for t in titles if titles.count(t) > 1)


def test_every_plant_names_the_test_holding_its_reference():
    for p in PLANTS:
        source = p.reference.split(":")[0]
        assert source == "none" or (ROOT / source).is_file(), (p.file, p.reference)


def test_the_design_plants_have_requirements():
    assert len(DESIGN_PLANTS) >= 20
    for p in DESIGN_PLANTS:
        assert "requirements" in tomllib.loads(p.path.read_text(encoding="utf-8")), p.file


def test_specs_are_cited_by_paths_inside_the_repository():
    # docs/reference/model-format.md, not ../shared/spec/model-format.md or a bare name
    files = subprocess.run(["git", "ls-files", "src", "tests"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    bad = re.compile(r"\.\./shared|(?<![/\w-])(model-format|json-output|seed-reference)\.md")
    found = [f"{f}:{n}" for f in files if f.endswith(".py")
             for n, line in enumerate((ROOT / f).read_text(encoding="utf-8").splitlines(), 1)
             if bad.search(line) and f != "tests/test_catalogue.py"]
    assert found == []
