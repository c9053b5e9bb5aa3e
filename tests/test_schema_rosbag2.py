"""The recorder's ``ros2msg`` schema text is byte for byte what rosbag2's recorder writes.

The oracle below is an independent transliteration of rosbag2_cpp's
``LocalMessageDefinitionSource`` (ros2/rosbag2,
rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp, commit
004dd3d1ce7aa7b9761269fa08e542df0c4b0d62): the class, its cache, the regexes copied from the C++ raw
strings, the std::set (sorted, unique) of dependencies named as the fields write them,
``seen_deps`` shared by the whole tree, the ``.idl`` fallback, and the package share directory
from ``ament_index`` (``get_package_share_directory``, as the C++ calls it).  It does not call
``orni.recording.mcap_writer``.  Its own reading of the rule is pinned by a hand-written
expected text for a small synthetic package.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from orni.recording import ORNI_TOPICS

# -- the oracle: rosbag2_cpp's LocalMessageDefinitionSource, in Python -------------------------
# static const std::regex MSG_FIELD_TYPE_REGEX{R"((?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+)"};
MSG_FIELD_TYPE_REGEX = re.compile(rb"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
# static const std::regex IDL_FIELD_TYPE_REGEX{R"((?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>))"};
IDL_FIELD_TYPE_REGEX = re.compile(rb'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
PRIMITIVE_TYPES = {b"bool", b"byte", b"char", b"float32", b"float64", b"int8", b"uint8",
                   b"int16", b"uint16", b"int32", b"uint32", b"int64", b"uint64", b"string"}
MAX_RECURSION_DEPTH = 50   # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
MSG, IDL = "msg", "idl"


class DefinitionNotFoundError(Exception):
    pass


class LocalMessageDefinitionSource:
    def __init__(self):
        self.msg_specs_by_definition_identifier = {}

    @staticmethod
    def parse_definition_dependencies(fmt, text, package_context):
        dependencies = set()        # std::set<std::string>
        if fmt == MSG:
            for m in MSG_FIELD_TYPE_REGEX.finditer(text):
                type_ = m.group(1)
                if type_ in PRIMITIVE_TYPES:
                    continue
                if b"/" not in type_:
                    dependencies.add(package_context + b"/" + type_)
                else:
                    dependencies.add(type_)
        else:
            for m in IDL_FIELD_TYPE_REGEX.finditer(text):
                dependencies.add(m.group(1))
        return sorted(dependencies)     # iteration order of a std::set<std::string>

    @staticmethod
    def delimiter(identifier):
        topic_type, fmt = identifier
        result = b"================================================================================\n"
        result += b"MSG: " if fmt == MSG else b"IDL: "
        result += topic_type
        result += b"\n"
        return result

    def load_message_spec(self, identifier):
        from ament_index_python.packages import get_package_share_directory

        if identifier in self.msg_specs_by_definition_identifier:
            return self.msg_specs_by_definition_identifier[identifier]
        topic_type, fmt = identifier
        ros_name = rb"[a-zA-Z][a-zA-Z0-9_]*"
        m = re.fullmatch(rb"(" + ros_name + rb")/(" + ros_name + rb")", topic_type)
        if m:
            package_name, namespace_name, type_name = m.group(1), b"msg", m.group(2)
        else:
            m = re.fullmatch(rb"(" + ros_name + rb")/(" + ros_name + rb")/(" + ros_name + rb")", topic_type)
            if not m:
                raise ValueError(f"Invalid topic_type: {topic_type}")
            package_name, namespace_name, type_name = m.groups()
        share_dir = get_package_share_directory(package_name.decode())
        path = f"{share_dir}/{namespace_name.decode()}/{type_name.decode()}.{fmt}"
        if not os.path.isfile(path):
            raise DefinitionNotFoundError(topic_type)
        with open(path, "rb") as f:          # std::ifstream + istreambuf_iterator: the raw bytes
            contents = f.read()
        spec = (self.parse_definition_dependencies(fmt, contents, package_name), contents)
        self.msg_specs_by_definition_identifier[identifier] = spec
        return spec

    def get_full_text(self, root_topic_type: str):
        seen_deps = set()
        root = root_topic_type.encode()

        def append_recursive(identifier, depth):
            if depth <= 0:
                raise RuntimeError("Reached max recursion depth resolving definition of " + root_topic_type)
            dependencies, text = self.load_message_spec(identifier)
            result = text
            for dep_name in dependencies:
                dep = (dep_name, identifier[1])
                if dep not in seen_deps:
                    seen_deps.add(dep)
                    result += b"\n"
                    result += self.delimiter(dep)
                    result += append_recursive(dep, depth - 1)
            return result

        try:
            return "ros2msg", append_recursive((root, MSG), MAX_RECURSION_DEPTH)
        except DefinitionNotFoundError:
            ident = (root, IDL)
            return "ros2idl", self.delimiter(ident) + append_recursive(ident, MAX_RECURSION_DEPTH)


def rosbag2_full_text(type_name: str):
    return LocalMessageDefinitionSource().get_full_text(type_name)


# -- the installed types that orni records --------------------------------------------------------
def _all_types():
    """Every type an orni recording holds, and every type they depend on (as roots too)."""
    out, todo = [], list(ORNI_TOPICS.values())
    while todo:
        t = todo.pop(0)
        if t in out:
            continue
        out.append(t)
        _enc, text = rosbag2_full_text(t)
        for line in text.decode().splitlines():
            if line.startswith("MSG: "):
                pkg, name = line[5:].split("/")[0], line[5:].split("/")[-1]
                todo.append(f"{pkg}/msg/{name}")
    return out


def test_schema_text_equals_rosbag2_for_every_recorded_type(ros_env):
    from orni.recording.mcap_writer import schema_definition, schema_text

    types = _all_types()
    assert "rosgraph_msgs/msg/Clock" in types and "std_msgs/msg/Header" in types and len(types) >= 12, types
    for t in types:
        enc, ref = rosbag2_full_text(t)
        assert enc == "ros2msg", t
        got_enc, got = schema_definition(t)
        assert got_enc == enc, t
        assert got.encode("utf-8") == ref, f"{t}: schema text differs from rosbag2's"
        assert schema_text(t) == got
    # the names after the delimiter are the field spellings, never normalized
    _, state = rosbag2_full_text("orni_msgs/msg/State")
    deps = [ln for ln in state.decode().splitlines() if ln.startswith("MSG: ")]
    assert deps == ["MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3",
                    "MSG: geometry_msgs/Wrench", "MSG: orni_msgs/FailureState", "MSG: std_msgs/Header",
                    "MSG: builtin_interfaces/Time"]
    _, clock = rosbag2_full_text("rosgraph_msgs/msg/Clock")
    assert clock.count(b"=" * 80) == 1 and b"\n" + b"=" * 80 + b"\nMSG: builtin_interfaces/Time\n" in clock


def test_recorded_file_holds_rosbag2_schema_bytes(tmp_path, ros_env):
    """The schemas inside a file the writer produced, byte for byte (Clock included)."""
    from mcap.reader import make_reader

    from synthetic_msgs import write_synthetic_recording

    out = tmp_path / "s.mcap"
    write_synthetic_recording(out, 5)
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    names = {s.name: s for s in summary.schemas.values()}
    assert set(names) == set(ORNI_TOPICS.values())
    for name, sch in names.items():
        enc, ref = rosbag2_full_text(name)
        assert (sch.encoding, sch.data) == (enc, ref), name


# -- the rule's corners, on synthetic packages --------------------------------------------------
def _pkg(prefix: Path, pkg: str, files: dict) -> None:
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True, exist_ok=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).write_text("")
    d = prefix / "share" / pkg / "msg"
    d.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (d / name).write_bytes(data)


@pytest.fixture()
def fake_prefix(tmp_path, monkeypatch):
    prefix = tmp_path / "prefix"
    _pkg(prefix, "alpha_msgs", {
        "Root.msg": (b"# Root: words in a comment Header x\n"
                     b"std_msgs/Header header\n"
                     b"beta_msgs/Leaf[] leaves\n"
                     b"Mid mid                 # a bare name: same package\n"
                     b"alpha_msgs/msg/Mid mid2 # the same type spelled with /msg/: another name to rosbag2\n"
                     b"string<=8 bounded\n"
                     b"float64[3] xyz\n"
                     b"uint8 CONST=3\n"),
        "Mid.msg": b"beta_msgs/Leaf leaf\nbuiltin_interfaces/Time t\n",
        "Broken.msg": b"int8 a\ngamma_msgs/Gone gone\n",
        "Wide.msg": b"wstring name\nbeta_msgs/Leaf leaf\n",
        "Wide.idl": b'#include "beta_msgs/msg/Leaf.idl"\n\nmodule alpha_msgs { module msg {\n'
                    b'  struct Wide { wstring name; beta_msgs::msg::Leaf leaf; };\n}; };\n',
    })
    _pkg(prefix, "beta_msgs", {
        "Leaf.msg": b"int32 x\r\nTwig twig\r\n",               # CRLF kept as bytes
        "Twig.msg": b"float32 w\n",
        "Leaf.idl": b'#include "beta_msgs/msg/Twig.idl"\n\nmodule beta_msgs { module msg {\n'
                    b'  struct Leaf { int32 x; beta_msgs::msg::Twig twig; };\n}; };\n',
        "Twig.idl": b"module beta_msgs { module msg {\n  struct Twig { float w; };\n}; };\n",
    })
    parts = [str(prefix)] + [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(parts))
    return prefix


def _file(prefix, pkg, name):
    return (prefix / "share" / pkg / "msg" / name).read_bytes()


def test_oracle_reading_of_the_rule_by_hand(fake_prefix, ros_env):
    """The rule spelt out by hand for alpha_msgs/msg/Mid, so the oracle itself is checked."""
    delim = b"\n" + b"=" * 80 + b"\n"
    time_msg = _file(Path(os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)[1]), "builtin_interfaces", "Time.msg")
    expected = (b"beta_msgs/Leaf leaf\nbuiltin_interfaces/Time t\n"
                + delim + b"MSG: beta_msgs/Leaf\n" + b"int32 x\r\nTwig twig\r\n"
                + delim + b"MSG: beta_msgs/Twig\n" + b"float32 w\n"
                + delim + b"MSG: builtin_interfaces/Time\n" + time_msg)
    assert rosbag2_full_text("alpha_msgs/msg/Mid") == ("ros2msg", expected)


def test_corner_cases_match_rosbag2(fake_prefix, ros_env):
    from orni.recording.mcap_writer import schema_definition

    for t in ("alpha_msgs/msg/Root", "alpha_msgs/msg/Mid", "alpha_msgs/msg/Wide", "beta_msgs/msg/Leaf"):
        enc, ref = rosbag2_full_text(t)
        got_enc, got = schema_definition(t)
        assert (got_enc, got.encode("utf-8")) == (enc, ref), t
    # Root: sorted as written ("alpha_msgs/Mid" < "alpha_msgs/msg/Mid" < "beta_msgs/Leaf" < "std_msgs/Header"),
    # each name once across the whole tree, bounded strings / arrays / constants no dependency
    _, root = schema_definition("alpha_msgs/msg/Root")
    assert [ln for ln in root.splitlines() if ln.startswith("MSG: ")] == [
        "MSG: alpha_msgs/Mid", "MSG: beta_msgs/Leaf", "MSG: beta_msgs/Twig", "MSG: builtin_interfaces/Time",
        "MSG: alpha_msgs/msg/Mid", "MSG: std_msgs/Header"]
    # a wstring field: rosbag2 finds no alpha_msgs/wstring.msg and writes the .idl files instead
    enc, wide = schema_definition("alpha_msgs/msg/Wide")
    assert enc == "ros2idl" and wide.startswith("=" * 80 + "\nIDL: alpha_msgs/msg/Wide\n#include")
    assert [ln for ln in wide.splitlines() if ln.startswith("IDL: ")] == [
        "IDL: alpha_msgs/msg/Wide", "IDL: beta_msgs/msg/Leaf", "IDL: beta_msgs/msg/Twig"]


def test_missing_type_is_one_line_error(fake_prefix, ros_env):
    from orni.recording.mcap_writer import RecordingError, schema_definition

    with pytest.raises(RecordingError) as ei:
        schema_definition("alpha_msgs/msg/Nope")
    msg = str(ei.value)
    assert "\n" not in msg and "alpha_msgs/msg/Nope" in msg and "Nope.msg" in msg and "AMENT_PREFIX_PATH" in msg
    with pytest.raises(RecordingError) as ei:
        schema_definition("alpha_msgs/msg/Broken")
    assert str(ei.value).startswith("message type 'alpha_msgs/msg/Broken': its dependency 'gamma_msgs/Gone' has "
                                    "no share/gamma_msgs/msg/Gone.msg under AMENT_PREFIX_PATH"), str(ei.value)
    with pytest.raises(RecordingError) as ei:
        schema_definition("not a type")
    assert "not a valid" in str(ei.value)
