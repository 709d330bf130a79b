"""JSON Schemas of the files gonio-fit writes, installed as ``gonio_fit.schema``.

- ``gonio-fit.control-points.v1.schema.json``: the control-point document
  (:mod:`gonio_fit.io.document`).
- ``GONIOFIT_materials_aspecular_color.schema.json``: the glTF 2.0 material
  extension of ``gonio export --to gltf`` (:mod:`gonio_fit.io.export`).
"""
