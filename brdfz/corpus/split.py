"""The fixed held-out split of the 151 reference materials.

These materials are never used for training the shipped model; they measure how the latent space
generalizes. Chosen by hand to span the kinds of appearance in MERL and EPFL: diffuse, glossy
dielectrics, metals, metallic paints, paints, fabrics, wood. None of them is one of the 19 real
RGL ``.bsdf`` files (those are training data, in place of the reference model's version).
"""

HELD_OUT = {
    # name: category
    "white-diffuse-bball": "diffuse",
    "yellow-matte-plastic": "diffuse",
    "paper_white_rgb": "diffuse",
    "green-acrylic": "glossy",
    "red-specular-plastic": "glossy",
    "specular-orange-phenolic": "glossy",
    "black-obsidian": "glossy",
    "alum-bronze": "metallic",
    "nickel": "metallic",
    "two-layer-silver": "metallic",
    "gold-metallic-paint2": "metallic-paint",
    "ilm_l3_37_metallic_rgb": "metallic-paint",
    "dark-red-paint": "paint",
    "white-paint": "paint",
    "blue-fabric": "fabric",
    "pink-felt": "fabric",
    "satin_gold_rgb": "fabric",
    "cherry-235": "wood",
}

# The 19 RGL measurements in ../shared/data/rgl (same names as EPFL materials of the reference model).
RGL_MEASURED = (
    "acrylic_felt_green_rgb", "acrylic_felt_pink_rgb", "acrylic_felt_purple_rgb", "acrylic_felt_white_rgb",
    "aurora_white_rgb", "cardboard_rgb", "cc_ibiza_sunset_rgb", "cc_nothern_aurora_rgb", "cg_sunflower_rgb",
    "chm_light_blue_rgb", "cm_toxic_green_rgb", "colodur_azure_4e_rgb", "colodur_connemara_4c_rgb",
    "ilm_l3_37_matte_rgb", "irid_flake_paint2_rgb", "paper_blue_rgb", "satin_purple_rgb",
    "vch_dragon_eye_red_rgb", "vch_golden_yellow_rgb",
)


def training_reference_names(all_names):
    """Reference materials used as tables for training: all minus held-out minus RGL-measured."""
    return [n for n in all_names if n not in HELD_OUT and n not in RGL_MEASURED]
