"""The lab's server side. Its first import puts the compiled control path in place where its
build is current (:mod:`backend.compiled`)."""

from backend import compiled as _compiled

_compiled.install()
