// LfD Studio's addition to viser's client page: `studio serve` inserts this script at the end of
// the page it hands out (studio/serve.py, `mount_studio`). It does one thing, and nothing else
// on the page depends on it.
//
// Keys pressed on a control of the panel stay in the panel. viser's camera listens on the
// document for W/A/S/D/Q/E and the arrow keys and lets only <input>, <textarea> and <select>
// keep them, so an arrow key on a focused slider thumb (a <div role="slider">) stepped the
// slider and, as well, started a camera move, showed the keyboard crosshair and redrew the 3D
// scene: a frame that, in a software-rendered browser, the scene update the step asked for then
// had to wait behind. React handles the key at its root element (#root), below <body>; stopping
// the event at <body> leaves the control's own handling whole and keeps the key from the
// camera's listener on the document. Keys pressed anywhere else (the 3D view, the page) still
// move the camera.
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
