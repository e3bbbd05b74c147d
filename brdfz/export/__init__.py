"""Export entries as source code for renderers: GLSL and C functions that evaluate a mainNet."""

from .shader import DEFAULT_PREFIX, LANGUAGES, ExportError, c_source, float32_literal, glsl_source, shader_source

__all__ = ["DEFAULT_PREFIX", "LANGUAGES", "ExportError", "c_source", "float32_literal", "glsl_source",
           "shader_source"]
