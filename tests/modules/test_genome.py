"""The tree genome: lattice placement, validate() naming node and face, JSON, stable hash."""

import json

import numpy as np
import pytest

from modules import BrainParams, Genome, InvalidGenome, Node, layout, random_genome, validate


def J(**children):
    return Node("joint", 0, (0.5, 0.0, 0.0, 0.5, 0.0, 0.0), dict(children))


def B(**children):
    return Node("brick", 0, (), dict(children))


def G(root, **kw):
    return Genome(root, BrainParams(), **kw)


def test_layout_hand_worked():
    # head -> front joint -> its left face brick; head -> rear brick
    g = G(Node("head", 0, (), {"front": J(left=B()), "rear": B()}))
    cells = {p.path: p.cell for p in layout(g)}
    assert cells == {"root": (0, 0, 0), "root/front": (1, 0, 0),
                     "root/front/left": (1, 1, 0), "root/rear": (-1, 0, 0)}
    # a child on the head's left face faces +y: its own left points to -x
    g2 = G(Node("head", 0, (), {"left": J(left=B())}))
    assert {p.path: p.cell for p in layout(g2)}["root/left/left"] == (-1, 1, 0)
    # rotating that joint by a quarter turn about its axis moves its left face to the top
    g3 = G(Node("head", 0, (), {"left": Node("joint", 1, J().params, {"left": B()})}))
    assert {p.path: p.cell for p in layout(g3)}["root/left/left"] == (0, 1, 1)


def test_layout_follows_a_node_changed_in_place_and_shares_read_only_frames():
    # layout caches cells and frames per skeleton (paths and quarter turns): turning a node
    # in place must give the new placement, equal to the hand-worked one above, and the
    # cached frames must not be writable by a caller
    inner = J(left=B())
    g = G(Node("head", 0, (), {"left": inner}))
    assert {p.path: p.cell for p in layout(g)}["root/left/left"] == (-1, 1, 0)
    inner.rotation = 1
    placed = {p.path: p for p in layout(g)}
    assert placed["root/left/left"].cell == (0, 1, 1)
    with pytest.raises(ValueError):
        placed["root/left"].rot[0, 0] = 5
    inner.rotation = 0
    assert {p.path: p.cell for p in layout(g)}["root/left/left"] == (-1, 1, 0)


def test_num_modules_and_dof():
    g = G(Node("head", 0, (), {"front": J(left=B(), front=J())}))
    assert g.num_modules == 4 and g.num_dof == 4


def test_overlap_is_refused_naming_both_nodes_and_the_face():
    # head/front/left/rear... build a ring: front -> left -> rear lands on head's left cell
    ring = Node("head", 0, (), {"front": J(left=J(left=B())), "left": B()})
    # root/front at (1,0,0); root/front/left at (1,1,0) facing +y; its left face points to -x
    # -> (0,1,0), which root/left already occupies
    with pytest.raises(InvalidGenome) as e:
        validate(G(ring))
    msg = str(e.value)
    assert "root/front/left/left" in msg and "root/left" in msg and "face 'left'" in msg
    assert "(0, 1, 0)" in msg


def test_rear_face_of_non_root_cannot_hold_a_child():
    with pytest.raises(InvalidGenome, match=r"node 'root/front'.*face 'rear'"):
        validate(G(Node("head", 0, (), {"front": J(rear=B())})))


@pytest.mark.parametrize("root,pattern", [
    (Node("joint", 0, (0.5, 0, 0, 0.5, 0, 0)), "root must be a head"),
    (Node("head", 0, (), {"top": Node("head")}), r"node 'root/top'.*only the root"),
    (Node("head", 0, (), {"front": Node("wheel")}), r"node 'root/front'.*unknown module type"),
    (Node("head", 0, (), {"front": Node("joint", 4, (0.5, 0, 0, 0.5, 0, 0))}), "rotation"),
    (Node("head", 0, (), {"front": Node("joint", 0, (0.5,))}), "6 parameters"),
    (Node("head", 0, (), {"front": Node("joint", 0, (1.5, 0, 0, 0.5, 0, 0))}),
     r"parameter 0 = 1.5 is outside \[0, 1\]"),
])
def test_bad_nodes_are_refused_with_reason(root, pattern):
    with pytest.raises(InvalidGenome, match=pattern):
        validate(G(root))


def test_limits_on_size_and_depth():
    chain = Node("head", 0, (), {"front": J(front=J(front=J()))})
    validate(G(chain.copy(), max_modules=4, max_depth=3))
    with pytest.raises(InvalidGenome, match=r"'root/front/front/front'.*max_modules = 3"):
        validate(G(chain.copy(), max_modules=3))
    with pytest.raises(InvalidGenome, match=r"'root/front/front/front'.*depth 3 exceeds max_depth 2"):
        validate(G(chain.copy(), max_depth=2))


def test_brain_bounds_checked():
    g = G(Node("head"))
    g.brain = BrainParams(frequency=9.0)
    with pytest.raises(InvalidGenome, match="frequency"):
        validate(g)


def test_json_round_trip_and_stable_hash():
    for seed in range(30):
        g = random_genome(np.random.default_rng(seed), max_modules=12)
        text = g.to_json()
        back = Genome.from_json(text)
        assert back == g and back.to_json() == text and back.hash() == g.hash()
    g = random_genome(np.random.default_rng(1), max_modules=8)
    assert json.loads(g.to_json())["body"]["type"] == "head"
    # the hash is a pure function of the content: recomputed independently from the dict
    import hashlib
    canon = json.dumps(g.to_dict(), sort_keys=True, separators=(",", ":"))
    assert g.hash() == hashlib.sha256(canon.encode()).hexdigest()
    h = g.copy()
    h.brain.frequency = min(3.0, h.brain.frequency + 0.1)
    assert h.hash() != g.hash()


@pytest.mark.parametrize("text,pattern", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "must be a JSON object"),
    ('{"format": "other"}', "format"),
    ('{"format": "robosphere.genome", "version": 1, "brain": {"frequency": 1, "coupling": 1, '
     '"weights": []}, "body": {"type": "head"}}', "weights must have"),
    ('{"format": "robosphere.genome", "version": 1, "brain": {"frequency": 1, "coupling": 1, '
     '"weights": [], "x": 1}, "body": {"type": "head"}}', "exactly the keys"),
])
def test_from_json_bad_text(text, pattern):
    with pytest.raises(InvalidGenome, match=pattern):
        Genome.from_json(text)


def test_from_json_deeply_nested_text_is_a_clear_error():
    deep = '{"children": ' * 5000 + "{}" + "}" * 5000
    with pytest.raises(InvalidGenome, match="nested too deeply"):
        Genome.from_json(deep)


def test_from_json_duplicate_face_and_bad_node():
    g = random_genome(np.random.default_rng(0), max_modules=2, min_modules=2)
    d = g.to_dict()
    d["body"]["children"] = {"front": {"type": "brick"}}
    text = json.dumps(d).replace('"children": {"front": {"type": "brick"}}',
                                 '"children": {"front": {"type": "brick"}, '
                                 '"front": {"type": "brick"}}')
    with pytest.raises(InvalidGenome, match="face 'front' holds two children"):
        Genome.from_json(text)
    d["body"]["children"] = {"side": {"type": "brick"}}
    with pytest.raises(InvalidGenome, match="unknown face 'side'"):
        Genome.from_json(json.dumps(d))
    d["body"]["children"] = {"front": {"type": "brick", "colour": "red"}}
    with pytest.raises(InvalidGenome, match=r"node 'root/front' has unknown keys"):
        Genome.from_json(json.dumps(d))
    with pytest.raises(TypeError):
        Genome.from_json(42)


def test_invalid_genome_is_a_value_error():
    assert issubclass(InvalidGenome, ValueError)


def test_genome_files(tmp_path):
    g = random_genome(np.random.default_rng(3), max_modules=6)
    p = g.save(tmp_path / "g.json")
    assert Genome.load(p) == g
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    with pytest.raises(InvalidGenome, match=r"bad\.json: genome text is not valid JSON"):
        Genome.load(bad)
    other = tmp_path / "other.json"
    other.write_text('{"kind": "locomotion"}')
    with pytest.raises(InvalidGenome, match=r"other\.json: not a genome"):
        Genome.load(other)
    binary = tmp_path / "b.json"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidGenome, match="not UTF-8"):
        Genome.load(binary)
    with pytest.raises(FileNotFoundError):
        Genome.load(tmp_path / "missing.json")
