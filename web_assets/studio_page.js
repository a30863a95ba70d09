// LfD Studio's additions to viser's client page: `studio serve` inserts this script at the end of
// the page it hands out (studio/serve.py, `mount_studio`), where it runs before viser's client
// (a module script, which waits for the page to be parsed). It does four things, and nothing
// else on the page depends on them.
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
// renderer's name (and whether it is a software one) are left in `window.__studioRenderer` for
// tests and the benchmark.
//
// 3. viser's background-image quad is drawn only while it shows an image. viser draws it over
// the whole view in every frame, and without an image (the studio never sets one) its fragment
// program discards every pixel; a software renderer still runs that program for each pixel,
// about 3.5 ms of a 30 ms frame in SwiftShader (docs/ui.md, "Measured"). Just before each render
// (the scene's onBeforeRender) the quad is made visible exactly when its material's `enabled`
// uniform is set, so `set_background_image` works as before.
//
// 4. In software WebGL a change keeps frames coming for 50 ms, not 250. viser draws for 250 ms
// after every render request (its RENDER_SETTLE_MS, a window for asynchronous follow-ups), so
// during a drag it never stops, and with two cores a frame drawn on the CPU takes it from the
// rest: the next input waits for the frame in progress, the server's refit runs slower, the
// update waits for a frame boundary (a Stiffness drag: 210 ms p95 with 250 ms of frames, 105
// with 50; docs/ui.md, "Measured"). viser's `requestRender` (a field of `__viserMutable`) is
// replaced by one that asks React Three Fiber for a frame and keeps asking, from the scene's
// onBeforeRender, for 50 ms and at least until two frames are drawn: the frame that applies an
// update and the one after it (which draws what React's effects changed without asking, such as
// a label's text). Changes made through React ask for their own frames, camera moves sustain
// themselves, and viser's 1 Hz heartbeat catches anything late. `?settle=MS` chooses the window on any renderer
// (`?settle=250`: viser's); with a GPU viser's own is kept. `__studioRenderer.settleMs` says
// which (null: viser's).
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
  const info = (window.__studioRenderer = {
    renderer: null, software: null, antialias: null, settleMs: null,
  });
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
      if (info.software === null) info.software = SOFTWARE.test(rendererName());
      const antialias = setting === "on" || (setting !== "off" && !info.software);
      if (!antialias) attributes = Object.assign({}, attributes, { antialias: false });
      if (info.antialias === null) info.antialias = antialias;
    }
    return getContext.call(this, type, attributes);
  };
})();

(() => {
  const SOFTWARE_SETTLE_MS = 50;
  const settingMs = Number.parseFloat(new URLSearchParams(window.location.search).get("settle"));
  const info = window.__studioRenderer;
  let settleMs = null; // null: viser's own window
  let settleUntil = 0;
  // Frames still owed to the last request: the one that applies it (viser drains its message
  // queue inside a frame) and the one after, which draws what React and its effects then
  // changed without asking for a frame (a label's new text), however late the first one came.
  let owed = 0;
  const invalidate = (scene) => {
    const root = scene.__r3f && scene.__r3f.root;
    if (root && root.getState) root.getState().invalidate();
  };
  const hook = (scene, mutable) => {
    const before = scene.onBeforeRender; // three's no-op, or whatever was set: still called
    let quad = null;
    const ours = function (...args) {
      const material = mutable.backgroundMaterial;
      if (material) {
        if (quad === null || quad.material !== material || quad.parent !== scene) {
          quad = scene.children.find((child) => child.material === material) || null;
        }
        if (quad !== null) quad.visible = Boolean(material.uniforms.enabled.value);
      }
      if (settleMs !== null) {
        if (owed > 0) owed -= 1;
        if (owed > 0 || performance.now() < settleUntil) invalidate(scene);
      }
      if (typeof before === "function") return before.apply(this, args);
    };
    ours.__studio = true;
    scene.onBeforeRender = ours;
  };
  const shorten = (scene, mutable) => {
    const request = () => {
      settleUntil = performance.now() + settleMs;
      owed = 2;
      invalidate(scene);
    };
    request.__studio = true;
    mutable.requestRender = request;
  };
  // The scene and viser's render request exist once its client has mounted; they are looked
  // for until then, and again should the viewer remount.
  setInterval(() => {
    const mutable = window.__viserMutable;
    const scene = mutable && mutable.scene;
    if (!scene) return;
    if (!(scene.onBeforeRender && scene.onBeforeRender.__studio)) hook(scene, mutable);
    if (settleMs === null) {
      if (Number.isFinite(settingMs)) settleMs = Math.max(0, settingMs);
      else if (info.software) settleMs = SOFTWARE_SETTLE_MS;
      info.settleMs = settleMs;
    }
    const request = mutable.requestRender;
    if (settleMs !== null && typeof request === "function" && !request.__studio) {
      shorten(scene, mutable);
    }
  }, 250);
})();
