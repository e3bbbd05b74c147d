"""Editing and exploring materials in a model's latent space (the paper's section 7.2).

- ``space``: a latent model seen as a function f_r(z, angles) with its trait directions
- ``albedo``: the directional albedo a(wo) (the paper's Eq. 17), the energy check of an edit
- ``mix``: latent interpolation and trait edits of latent entries
- ``geodesic``: blends along a geodesic of the decoder's pull-back metric (a curved latent path)
- ``render``: small sphere renderings from point evaluations (thumbnails, rendering PSNR)
- ``measure``: measured properties of a BRDF (albedo, lobe width, ...) to judge edits
- ``neighbours``: nearest entries of a library by latent distance
- ``explore``: the static explorer site of a library
"""
