"""The README and docs/ against the code: every module, path and link they name exists."""
from .docs_check import folder_map_problems, page_problems, readme_problems


def test_every_name_path_and_link_in_the_docs_resolves():
    problems, counts = page_problems()
    assert problems == []
    assert counts["distinct_names"] > 50 and counts["links"] > 20


def test_the_readme_fits_states_the_test_command_and_links_every_docs_page():
    assert readme_problems() == []


def test_the_architecture_page_maps_every_module():
    assert folder_map_problems() == []
