"""Bodies: validation, variation (SPEC.md, Body), dissimilarity and descriptors."""
import numpy as np
import pytest

from vsr_evolution.core.genotype import diversity, mutate, mutate_voxels, random_body
from vsr_sim import body as vbody

WALKER = vbody.parse("00000/33333/30003/30003/40004")


@pytest.mark.parametrize("bad,message", [
    (np.ones((4, 5), int) * 3, "must be 5 x 5"),
    (np.full((5, 5), 5), "values must be in 0..4"),
    (np.full((5, 5), -1), "values must be in 0..4"),
    (np.full((5, 5), 2.5), "integers"),
    (np.full((5, 5), np.nan), "integers"),
    (np.zeros((5, 5), int), "empty"),
    (np.array([[3, 0, 3, 0, 0]] + [[0] * 5] * 4), "not 4-connected"),
    (np.array([[1, 2, 1, 0, 0]] + [[0] * 5] * 4), "no actuator"),
])
def test_invalid_bodies_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        vbody.validate(bad)


def test_diagonal_contact_is_not_connected():
    body = np.zeros((5, 5), int)
    body[0, 0] = body[1, 1] = 3
    assert "not 4-connected" in vbody.problem(body)


def test_parts_are_counted_as_scipys_ndimage_label_counts_them():
    """The flood fill that replaced ndimage.label (an import of 0.3 s in every node)."""
    from scipy import ndimage
    rng = np.random.default_rng(3)
    for density in (0.2, 0.4, 0.6, 0.8):
        for _ in range(1500):
            filled = rng.random((5, 5)) < density
            assert vbody.four_connected_parts(filled) == \
                ndimage.label(filled, structure=ndimage.generate_binary_structure(2, 1))[1], filled


def test_parse_and_text_round_trip():
    assert vbody.to_text(WALKER) == "00000/33333/30003/30003/40004"
    for text in ("0000/33333/30003/30003/40004", "00000/33333/30003/30003/4000x", "1"):
        with pytest.raises(ValueError, match="5 rows of 5 digits"):
            vbody.parse(text)


def test_random_bodies_have_10_to_20_voxels_and_are_valid():
    rng = np.random.default_rng(1)
    sizes = set()
    for _ in range(2000):
        body = random_body(rng)
        assert vbody.problem(body) is None
        sizes.add(int(np.count_nonzero(body)))
    assert sizes == set(range(10, 21))


def test_the_authors_random_body_grows_from_an_actuator_voxel():
    for seed in range(200):
        body = random_body(np.random.default_rng(seed), from_actuator=True)
        draws = np.random.default_rng(seed)
        size, kind, cell = draws.integers(10, 21), draws.integers(3, 5), draws.integers(25)   # as random_body draws
        assert vbody.problem(body) is None and body.flat[cell] == kind and 10 <= size <= 20


def test_the_authors_mutation_adds_changes_or_deletes_one_to_three_voxels():
    rng = np.random.default_rng(3)
    body = random_body(rng)
    kinds = set()
    for i in range(3000):
        child = mutate_voxels(body, rng)
        assert vbody.problem(child) is None and 5 <= np.count_nonzero(child) <= 25
        grown = int(np.count_nonzero(child)) - int(np.count_nonzero(body))
        changed = int(np.count_nonzero((child != body) & (child != 0) & (body != 0)))
        kinds.add(("add", grown) if grown > 0 else ("delete", -grown) if grown < 0 else ("change", changed))
        assert grown == 0 or changed == 0                        # one kind a mutation
        body = child if i % 50 else random_body(rng)
    expected = {(kind, n) for kind in ("add", "change", "delete") for n in (1, 2, 3)}
    assert expected <= kinds <= expected | {("change", 0)}       # a voxel changed twice can come back


def test_ten_thousand_mutations_never_give_an_invalid_body():
    rng = np.random.default_rng(2)
    body = random_body(rng)
    changed = set()
    for i in range(10_000):
        child = mutate(body, rng)
        assert vbody.problem(child) is None
        assert 5 <= np.count_nonzero(child) <= 25
        changed.add(int(np.count_nonzero(child != body)))
        body = child if i % 50 else random_body(rng)
    assert changed == {1, 2, 3}


def test_dissimilarity_aligns_centres_of_mass():
    shifted = np.zeros((5, 5), int)
    shifted[:4, 1:] = WALKER[1:, :4]
    assert vbody.dissimilarity(WALKER, WALKER) == 0
    other = WALKER.copy()
    other[4, 4] = 0            # 13 voxels, centre of mass moves by less than half a cell
    assert vbody.dissimilarity(WALKER, other) == 1
    # A body and its translate: the centres differ by a whole cell, so the distance is 0.
    single_row = np.zeros((5, 5), int)
    single_row[0, :3] = 3
    lower = np.zeros((5, 5), int)
    lower[3, 2:] = 3
    assert vbody.dissimilarity(single_row, lower) == 0


def test_dissimilarity_is_symmetric_and_counts_material():
    rng = np.random.default_rng(3)
    bodies = [random_body(rng) for _ in range(40)]
    for a, b in zip(bodies, bodies[1:]):
        assert vbody.dissimilarity(a, b) == vbody.dissimilarity(b, a)
    softer = WALKER.copy()
    softer[1, 1] = 2
    assert vbody.dissimilarity(WALKER, softer) == 1


def test_descriptors():
    full = np.full((5, 5), 4)
    assert vbody.active_rate(full) == 1.0 and vbody.compactness(full) == pytest.approx(1.0)
    assert vbody.active_rate(WALKER) == 1.0
    mixed = vbody.parse("00000/00000/00000/13000/22000")
    assert vbody.active_rate(mixed) == 0.25
    assert vbody.compactness(mixed) == pytest.approx(1.0)
    ell = vbody.parse("30000/30000/33000/00000/00000")    # hull (0,0) (0,1) (2,2) (3,2) (3,0): area 5
    assert vbody.compactness(ell) == pytest.approx(4 / 5)


def test_diversity_is_the_mean_pairwise_dissimilarity():
    rng = np.random.default_rng(4)
    bodies = [random_body(rng) for _ in range(5)]
    pairs = [vbody.dissimilarity(a, b) for i, a in enumerate(bodies) for b in bodies[i + 1:]]
    assert diversity(bodies) == pytest.approx(np.mean(pairs))
    assert diversity(bodies[:1]) == 0.0
