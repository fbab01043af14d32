"""ctypes bindings of the compiled C: the controller (``controller``: ``phf_law``,
``phf_step``, the record layouts checked at load), the C estimators (``estimators``) and the
kernels' individual functions (``kernels``). Nothing here builds or derives.
"""
