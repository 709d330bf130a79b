"""Design state of the interactive viewer: plain Python, no Qt.

Shimizu, Meyer & Wingard, *Interactive Goniochromatic Color Design*, section 5. The
modules:

- :mod:`.state`: :class:`Design` (data points, control points face/flop/travel θc,
  gloss; paper 2.1; for a measured paint the residual layer that keeps its readings,
  :mod:`gonio_fit.measured`; optionally the stretched exponential as its model,
  :class:`Stretched`) and how an edit rebuilds one, with its warnings;
- :mod:`.gamut`: the one display-gamut test the warning and the wheel share;
- :mod:`.edits`: the editor's edits (data points 5.1, hue/saturation/brightness
  5.2, face/flop/travel θc 5.3, gloss 5.5, the residual layer's fade);
- :mod:`.variations`: the variations grids (5.4), steps in ΔE00;
- :mod:`.palette`: undo/redo and the palette (5.6), names told apart;
- :mod:`.compare`: ΔE00 to a standard, the design under another illuminant;
- :mod:`.library`: documents, instrument exports and the bundled panels in and out.

Everything is re-exported here (``from gonio_fit.viewer import design as D``).
"""

from gonio_fit.viewer.design.compare import (
    VIEW_ILLUMINANTS,
    compare_to_standard,
    prepare_illuminants,
    under_illuminant,
)
from gonio_fit.viewer.design.edits import (
    hsb_handle,
    hsb_transform,
    move_arrow,
    move_hsb_handle,
    move_point,
    move_point_ab,
    set_control,
    set_face_ab,
    set_fade,
    set_flop_ab,
    set_gloss,
    set_model,
    set_sharpness,
    set_travel,
    shift_lightness,
)
from gonio_fit.viewer.design.gamut import GAMUT_ANGLES_DEG, in_display_gamut
from gonio_fit.viewer.design.library import (
    bundled_designs,
    design_from_sample,
    design_to_sample,
    designs_from_samples,
    export_for_manufacture,
    load_designs,
    load_designs_any,
    save_designs,
)
from gonio_fit.viewer.design.palette import History, Palette, display_names
from gonio_fit.viewer.design.state import (
    AB_LIMIT,
    CHANNELS,
    DEFAULT_GLOSS_GU,
    FLAG_TEXT,
    GLOSS_RANGE_GU,
    L_MAX,
    MANUFACTURE_ANGLES_DEG,
    MODELS,
    SEXP_SHARPNESS_RANGE,
    SEXP_TAU_RANGE_DEG,
    TRAVEL_MAX_DEG,
    TRAVEL_MIN_DEG,
    Design,
    Stretched,
    describe_flags,
    design_from_control,
)
from gonio_fit.viewer.design.variations import (
    VARIATION_CATEGORIES,
    Variation,
    VariationSteps,
    design_delta_e00,
    grid_shape,
    variations,
)

__all__ = [
    "AB_LIMIT", "CHANNELS", "DEFAULT_GLOSS_GU", "FLAG_TEXT", "GAMUT_ANGLES_DEG",
    "GLOSS_RANGE_GU", "L_MAX", "MANUFACTURE_ANGLES_DEG", "MODELS", "SEXP_SHARPNESS_RANGE",
    "SEXP_TAU_RANGE_DEG", "TRAVEL_MAX_DEG", "TRAVEL_MIN_DEG",
    "VARIATION_CATEGORIES", "VIEW_ILLUMINANTS", "Design", "History", "Palette", "Variation",
    "Stretched", "VariationSteps", "bundled_designs", "compare_to_standard", "describe_flags",
    "design_delta_e00", "design_from_control", "design_from_sample", "design_to_sample",
    "designs_from_samples", "display_names", "export_for_manufacture", "grid_shape",
    "hsb_handle", "hsb_transform", "in_display_gamut", "load_designs", "load_designs_any",
    "move_arrow", "move_hsb_handle", "move_point", "move_point_ab", "prepare_illuminants",
    "save_designs",
    "set_control", "set_face_ab", "set_fade", "set_flop_ab", "set_gloss", "set_model",
    "set_sharpness", "set_travel",
    "shift_lightness",
    "under_illuminant", "variations",
]
