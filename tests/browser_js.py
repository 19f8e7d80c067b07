"""JavaScript shared by the headless-Chromium probes of the exported animation.

``PIXELS_JS`` defines ``pixels()`` inside a probe's ``try`` block, once
``THREE``, ``r`` (the renderer) and ``cam`` are set: the scene rendered
off-screen at half size, as RGBA bytes, so that a probe can compare the
pixels with and without a node.
"""

PIXELS_JS = """\
    var w = Math.floor(r.domElement.width / 2), h = Math.floor(r.domElement.height / 2);
    var target = new THREE.WebGLRenderTarget(w, h);
    function pixels() {
      r.setRenderTarget(target); r.render(viewer.scene, cam);
      var buf = new Uint8Array(w * h * 4); r.readRenderTargetPixels(target, 0, 0, w, h, buf);
      r.setRenderTarget(null); return buf;
    }
"""
