"""bento_sim.yamlio: libyaml's parser under PyYAML's safe constructor."""
import pytest
import yaml

from bento_control.paths import share_dir
from bento_sim import yamlio


def test_libyaml_is_used_and_reads_every_config_file_as_the_python_parser_does():
    assert yaml.__with_libyaml__ and yamlio.LOADER is yaml.CSafeLoader  # PyPI's wheels have libyaml
    files = sorted((share_dir() / "config").rglob("*.yaml"))
    assert len(files) >= 9  # config/*.yaml and config/studies/*.yaml
    for path in files:
        text = path.read_text()
        assert yamlio.safe_load(text) == yaml.safe_load(text), path


def test_it_is_a_safe_loader_and_raises_pyyamls_errors():
    assert yamlio.safe_load("a: [1, 2.5, x]\nb: {c: null}\n") == {"a": [1, 2.5, "x"],
                                                                  "b": {"c": None}}
    with pytest.raises(yaml.constructor.ConstructorError):
        yamlio.safe_load("!!python/object/apply:os.getcwd []")
    with pytest.raises(yaml.YAMLError):
        yamlio.safe_load("a: [1, 2")
