"""stepstl.textio: what outside text may look like, and the one error each oddity gives."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.errors import SceneError
from stepstl.textio import (
    MAX_DEPTH,
    REDACTED,
    check_depth,
    decode,
    loads_json,
    loads_yaml,
    printable,
    redact,
)

TEXT = '{"name": "red_cube", "size": [0.02, 0.02]}'


@pytest.mark.parametrize("data", [
    TEXT.encode(), b"\xef\xbb\xbf" + TEXT.encode(), TEXT.encode("utf-16"),
    TEXT.encode("utf-32"), b"\xfe\xff" + TEXT.encode("utf-16-be"),
], ids=["utf-8", "utf-8-bom", "utf-16", "utf-32", "utf-16-be"])
def test_every_marked_encoding_decodes_to_the_same_text(data):
    assert decode(data, "x", SceneError) == TEXT


@pytest.mark.parametrize("data, message", [
    (TEXT.encode("utf-16-le"), "looks like UTF-16 without a byte-order mark"),
    (b'{"a": "\xff"}', r"byte 0xff at offset 7 is not UTF-8"),
    (b"\xff\xfe\x00\xd8", "UTF-16-LE byte-order mark but is not valid"),
])
def test_undecodable_bytes_name_the_problem(data, message):
    with pytest.raises(SceneError, match=message):
        decode(data, "scene file 'a.yaml'", SceneError)


def test_json_nesting_and_number_limits():
    assert loads_json("[" * MAX_DEPTH + "]" * MAX_DEPTH, "x", ValueError) is not None
    for text, message in [
        ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "levels deep"),
        ("[" * 100_000, "levels deep"),
        ('{"n": ' + "7" * 5000 + "}", "5000 digits"),
        ('{"n": 1e400}', "beyond the float range"),
        ('{"n": NaN}', "NaN is not a JSON number"),
        ('{"n": ', "not valid JSON"),
    ]:
        with pytest.raises(SceneError, match=message):
            loads_json(text, "scene", SceneError)


def test_brackets_inside_strings_do_not_count_as_nesting():
    text = json.dumps({"text": "[" * 500 + '\\"' + "{" * 500})
    assert loads_json(text, "x", SceneError)["text"].startswith("[[[")


def test_yaml_nesting_and_number_limits():
    block = "".join(f"{'  ' * i}k{i}:\n" for i in range(3000)) + "  " * 3000 + "v: 1\n"
    with pytest.raises(SceneError, match="nesting too deep|levels deep"):
        loads_yaml(block, "scene", SceneError)
    with pytest.raises(SceneError, match="more than 400 digits"):
        loads_yaml("a: " + "1" * 401, "scene", SceneError)
    assert loads_yaml("\ufeffa: [1, 2]", "scene", SceneError) == {"a": [1, 2]}


def test_check_depth_is_iterative():
    value = 0
    for _ in range(50_000):
        value = [value]
    with pytest.raises(SceneError, match="more than 64 levels"):
        check_depth(value, "x", SceneError)


@settings(max_examples=200, deadline=None)
@given(st.text())
def test_printable_text_always_encodes_as_utf8(text):
    printable(text).encode("utf-8")
    if not any(0xD800 <= ord(c) <= 0xDFFF for c in text):
        assert printable(text) == text


def test_redact_removes_the_key_and_token_shaped_text():
    text = ("auth: Bearer abc.DEF-123456789 key=sk-proj-AbCdEf0123456789xyz "
            "and the configured one: local-key-42 again local-key-42")
    out = redact(text, ("local-key-42",))
    for secret in ("abc.DEF-123456789", "sk-proj-AbCdEf0123456789xyz", "local-key-42"):
        assert secret not in out
    assert out.count(REDACTED) == 4
    # words that merely look like identifiers stay
    assert redact("key_points_of_the_scene bearer of news") == "key_points_of_the_scene bearer of news"
    assert redact("none", ("none",)) == "none"  # a placeholder key is too short to hunt for


def test_yaml_aliases_do_not_blow_up_the_depth_walk():
    import time

    lines = ["a0: &a0 [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]
    start = time.perf_counter()
    data = loads_yaml("\n".join(lines) + "\n", "scene", SceneError)  # 10^10 paths, 10 lists
    assert time.perf_counter() - start < 2.0
    assert len(data) == 10
    deep_alias = "x: &x [[[[[[[[[[1]]]]]]]]]]\n" + "".join(
        f"y{i}: &y{i} [*{'x' if i == 0 else f'y{i - 1}'}]\n" for i in range(60))
    with pytest.raises(SceneError, match="levels deep"):
        loads_yaml(deep_alias, "scene", SceneError)
