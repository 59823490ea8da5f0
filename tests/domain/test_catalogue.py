import pytest

from nsman.domain.catalogue import CatalogueError, hots, parse_catalogue, synhots

# Table 11 of the paper, blue numbers (SynHOTS).
TABLE11_CATEGORIES = {
    "apple": 1, "banana": 1, "book": 6, "bowl": 4, "soda_can": 5, "cup": 4, "fork": 1, "juice_box": 4,
    "keyboard": 1, "knife": 1, "laptop": 2, "lemon": 1, "marker": 3, "milk": 1, "mouse": 1, "orange": 1,
    "peach": 1, "mug": 4, "pear": 1, "pen": 4, "plate": 3, "pringles": 3, "scissors": 1, "sponge": 3, "spoon": 1,
}
TABLE11_SUPER = {"edible": 13, "electronics": 4, "fruits": 6, "kitchenware": 18, "stationery": 17}
TABLE11_COLORS = {"red": 9, "yellow": 6, "purple": 2, "pink": 3, "black": 7, "silver": 3, "orange": 4, "green": 9,
                  "blue": 8, "white": 7}
TABLE11_MATERIALS = {"glass": 3, "metal": 4, "paper": 7, "ceramic": 11, "aluminium": 5, "organic": 6, "plastic": 19,
                     "synthetic": 3}


def test_synhots_matches_table_11():
    cat = synhots()
    assert len(cat) == 58
    for attr, values, table in (
        ("category", cat.categories, TABLE11_CATEGORIES),
        ("supercategory", cat.supercategories, TABLE11_SUPER),
        ("color", cat.colors, TABLE11_COLORS),
        ("material", cat.materials, TABLE11_MATERIALS),
    ):
        assert {v: cat.count(attr, v) for v in values} == table, attr


def test_synhots_dimensions_are_real_world_sizes():
    for inst in synhots():
        assert all(0.005 <= d <= 0.5 for d in inst.dims), inst
    cat = synhots()
    assert cat["keyboard"].volume > cat["apple"].volume > cat["pen_black"].volume


def test_instance_level_names_of_table_12():
    cat = synhots()
    assert cat["can_coke"].open_names == ("coca-cola",)
    assert "coke" in cat["can_coke"].heldout_open
    assert cat["juice_mango"].open_names == ("mango juice",)
    assert {i.name for i in cat if i.category == "book" and i.open_names} == {
        "book_scifi", "book_animals", "book_coding", "book_cv", "book_mystery", "book_ripe"}


def test_hots_catalogue():
    cat = hots()
    assert len(cat) == 46
    assert len(cat.categories) == 25
    assert "stapler" in cat.categories and "monitor" in cat.categories
    assert "transparent" in cat.colors  # HOTS brings attribute values SynHOTS lacks


def test_malformed_catalogue_names_file_line_and_field(tmp_path):
    p = tmp_path / "bad.tsv"
    p.write_text("instance\tsupercategory\tcategory\tcolor\tmaterial\tshape\tlx\tly\tlz\n"
                 "mug\tkitchenware\tmug\tred\tceramic\tmug\t12\t8\t9\n"
                 "cup\tkitchenware\tcup\tmauve\tglass\tcup\t7\t7\t9\n")
    with pytest.raises(CatalogueError, match=r"bad.tsv:3: field 'color': 'mauve'"):
        parse_catalogue(p, "bad")
    p.write_text("instance\tsupercategory\tcategory\tcolor\tmaterial\tshape\tlx\tly\tlz\n"
                 "mug\tkitchenware\tmug\tred\tceramic\tmug\ttwelve\t8\t9\n")
    with pytest.raises(CatalogueError, match=r"bad.tsv:2: fields lx/ly/lz"):
        parse_catalogue(p, "bad")


def test_hots_sim_adds_shapes_and_sizes_to_the_hots_catalogue(tmp_path):
    from nsman.domain.catalogue import hots_sim, with_shapes

    sim, real = hots_sim(), hots()
    assert [(i.name, i.category, i.color, i.material) for i in sim] == [
        (i.name, i.category, i.color, i.material) for i in real]
    assert sim["monitor"].shape == "monitor" and sim["can_coke"].dims == (0.066, 0.066, 0.122)
    header = "instance\tshape\tlx\tly\tlz\n"
    rows = "".join(f"{i.name}\tbox\t5\t5\t5\n" for i in real)
    p = tmp_path / "shapes.tsv"
    p.write_text(header + rows.replace("stapler\tbox\t5\t5\t5\n", ""))
    with pytest.raises(CatalogueError, match=r"shapes.tsv: no row for stapler"):
        with_shapes(real, p, "x")
    p.write_text(header + rows + "teapot\tbox\t5\t5\t5\n")
    with pytest.raises(CatalogueError, match=r"shapes.tsv:48: field 'instance': 'teapot' is not an instance"):
        with_shapes(real, p, "x")
    p.write_text(header + rows.replace("apple\tbox\t5\t5\t5", "apple\tbox\t5\t0\t5"))
    with pytest.raises(CatalogueError, match=r"shapes.tsv:2: fields lx/ly/lz must be positive"):
        with_shapes(real, p, "x")
