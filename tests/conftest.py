import os

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
