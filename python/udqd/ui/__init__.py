"""The interactive design session in the browser: ``udqd ui``.

:mod:`udqd.ui.service` holds a :class:`~udqd.DesignSession` with its
hand-made selection and worker thread, :mod:`udqd.ui.server` serves it as an
HTTP API (FastAPI) and one static page (plotly, shipped in ``static/``).
Needs the ``ui`` extra: ``pip install "udqd[ui]"``.
"""
