// Glue for the widget and the static HTML, which load as one module without a server:
// THREE_SOURCE (the text of three.js, defined just before this file) is imported from a
// blob URL, once per page.
function loadThree() {
  if (!globalThis.__bonesThree) {
    const url = URL.createObjectURL(new Blob([THREE_SOURCE], {type: "text/javascript"}));
    globalThis.__bonesThree = import(url);
  }
  return globalThis.__bonesThree;
}

function fromBase64(text) {
  const raw = atob(text);
  const bytes = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  return bytes;
}
