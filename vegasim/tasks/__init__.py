"""The player's tasks: each one's cost features (what the latency models read) and its real
computation (what makes the image).

=============  ==========================================  ===================================
task           cost features (per run of the task)         real computation
=============  ==========================================  ===================================
reconstruct    ``gaussians`` (+ ``objects`` = 1)            :mod:`.reconstruct`: the frame's
                                                           non-colour attributes of an object
gov_switch     ``bytes`` of the new big hash and MLP       (loading; nothing to compute)
cull           ``objects`` tested                          :mod:`.cull`: boxes vs 6 planes
hash           ``gaussians``                               :mod:`.colour`: hash embedding
mlp            ``gaussians``                               :mod:`.colour`: MLP to RGB
sort           ``gaussians``, ``gaussians_log2``           :mod:`.sort`: depth keys, argsort
raster         ``gaussians``, ``tile_pairs``, ``pixels``,   :mod:`.raster`: merged order and
               ``objects``                                 the rasterizer
=============  ==========================================  ===================================

Priority (paper Eq. 8) and proximity are in :mod:`.priority`. Feature functions are cheap
and never look at the rendered image, so a timeline-only run (``--no-render``) and a full run
give the same timeline.
"""
