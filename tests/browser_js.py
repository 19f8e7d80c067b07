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

# The end of a probe: its ``out`` object written as JSON into ``<pre id="pinvsc-probe">``, which the test
# reads from Chromium's --dump-dom, a second after the page loaded.
REPORT_JS = """\
  } catch (e) { out.error = String(e) + " " + e.stack; }
  var pre = document.createElement("pre");
  pre.id = "pinvsc-probe"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
}, 1000); });
</script>
"""
