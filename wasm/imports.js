// What speechface.wasm imports beyond WASI, for emcc to leave as imports of "env" (js/src/core.js
// provides them): the host's clock in milliseconds, a double (engine/realtime.cpp).
mergeInto(LibraryManager.library, {
  speechface_now_ms: function () {},
});
