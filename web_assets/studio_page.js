// LfD Studio's additions to viser's client page: `studio serve` inserts this script at the end of
// the page it hands out (studio/serve.py, `mount_studio`), where it runs before viser's client
// (a module script, which waits for the page to be parsed). It does two things, and nothing else
// on the page depends on them.
//
// 1. Keys pressed on a control of the panel stay in the panel. viser's camera listens on the
// document for W/A/S/D/Q/E and the arrow keys and lets only <input>, <textarea> and <select>
// keep them, so an arrow key on a focused slider thumb (a <div role="slider">) stepped the
// slider and, as well, started a camera move, showed the keyboard crosshair and redrew the 3D
// scene: a frame that, in a software-rendered browser, the scene update the step asked for then
// had to wait behind. React handles the key at its root element (#root), below <body>; stopping
// the event at <body> leaves the control's own handling whole and keeps the key from the
// camera's listener on the document. Keys pressed anywhere else (the 3D view, the page) still
// move the camera.
//
// 2. No multisample antialiasing where WebGL is rendered in software (SwiftShader, llvmpipe: a
// machine or a virtual machine without a GPU). There the 4× samples cost about 17 ms of a 43 ms
// frame (docs/ui.md, "Measured"), and every scene update waits for a frame or two. The 3D view's
// WebGL context is made without them; edges look jagged. The page's address decides otherwise:
// `?antialias=on` keeps them, `?antialias=off` drops them on any renderer. The choice and the
// renderer's name are left in `window.__studioRenderer` for tests and the benchmark.
(() => {
  const CAMERA_KEYS = new Set([
    "KeyW", "KeyA", "KeyS", "KeyD", "KeyQ", "KeyE",
    "ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight",
  ]);
  const CONTROLS = [
    "button", "a[href]", "[role='slider']", "[role='tab']", "[role='button']",
    "[role='checkbox']", "[role='switch']", "[role='radio']", "[role='combobox']",
    "[role='listbox']", "[role='option']", "[role='menuitem']", "[role='spinbutton']",
  ].join(",");
  const fromControl = (target) =>
    target instanceof Element && target.tagName !== "CANVAS" && target.closest(CONTROLS) !== null;
  document.body.addEventListener("keydown", (event) => {
    if (CAMERA_KEYS.has(event.code) && fromControl(event.target)) event.stopPropagation();
  });
})();

(() => {
  const setting = new URLSearchParams(window.location.search).get("antialias");
  const SOFTWARE = /swiftshader|llvmpipe|softpipe|software rasterizer|basic render driver/i;
  const getContext = HTMLCanvasElement.prototype.getContext;
  const info = (window.__studioRenderer = { renderer: null, antialias: null });
  const rendererName = () => {
    // Asked once, of a throwaway context (a context's attributes are fixed when it is made).
    if (info.renderer === null) {
      info.renderer = "";
      try {
        const gl = getContext.call(document.createElement("canvas"), "webgl2");
        if (gl) {
          const debug = gl.getExtension("WEBGL_debug_renderer_info");
          info.renderer = String(
            gl.getParameter(debug ? debug.UNMASKED_RENDERER_WEBGL : gl.RENDERER),
          );
          const lose = gl.getExtension("WEBGL_lose_context");
          if (lose) lose.loseContext();
        }
      } catch (e) {
        info.renderer = "";
      }
    }
    return info.renderer;
  };
  HTMLCanvasElement.prototype.getContext = function (type, attributes) {
    if (type === "webgl2" || type === "webgl") {
      const antialias =
        setting === "on" || (setting !== "off" && !SOFTWARE.test(rendererName()));
      if (!antialias) attributes = Object.assign({}, attributes, { antialias: false });
      if (info.antialias === null) info.antialias = antialias;
    }
    return getContext.call(this, type, attributes);
  };
})();
