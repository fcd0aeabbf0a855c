"""The document formats every reader shares.

* :mod:`cosim.documents.loader`: safe YAML 1.2 with line numbers (``LineDict``), ``--set`` values;
* :mod:`cosim.documents.reader`: typed key-path access that collects :class:`cosim.errors.Problem`;
* :mod:`cosim.documents.xsd`: the ``xs:double`` spelling of numbers written into XML.
"""
