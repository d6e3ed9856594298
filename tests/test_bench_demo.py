"""The demo benchmark's edit: the commands it takes from README.md, as the README writes them, and
when the page's answers are taken to have settled."""

from dcs_debug.bench_demo import _settled, readme_command, readme_commands, with_option


def test_the_readme_edit_and_its_rerun_are_read_from_the_readme():
    commands = readme_commands()
    edit = readme_command(commands, "landmarks", "edit")
    assert edit == ["dcsflow", "landmarks", "edit", "demo.dcs", "--frame", "30", "--landmark", "2.1",
                    "--xyz", "0", "-78", "104"]
    assert readme_command(commands, "run") == ["dcsflow", "run", "graphs/demo.yaml", "--explain"]
    assert readme_command(commands, "markup") == ["dcsflow", "markup", "demo.dcs"]


def test_an_option_is_replaced_with_all_its_values_or_added():
    edit = ["dcsflow", "landmarks", "edit", "s", "--frame", "30", "--xyz", "0", "-78", "104"]
    assert with_option(edit, "--xyz", "1", "2", "3") == [*edit[:7], "1", "2", "3"]
    assert with_option(edit, "--frame", "5") == [*edit[:5], "5", *edit[6:]]
    assert with_option(["dcsflow", "markup", "s"], "--port", "0") == ["dcsflow", "markup", "s", "--port", "0"]


def test_an_answer_has_settled_from_the_first_of_its_last_run_equal_to_the_final_one():
    assert _settled([(0.2, b"old"), (0.4, b"new"), (0.6, None), (0.8, b"new"), (1.0, b"new")], b"new") == 0.8
    assert _settled([(0.2, b"new"), (0.4, b"new")], b"new") == 0.2
    assert _settled([], b"new") == float("inf")
    assert _settled([(0.2, b"new"), (0.4, b"old")], b"new") == float("inf")
