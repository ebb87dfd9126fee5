// speechface viewer: the page's buttons and start (state.js lists the scripts).

for (const b of document.querySelectorAll(".tab"))
  b.onclick = () => {
    for (const o of document.querySelectorAll(".tab")) o.classList.toggle("on", o === b);
    $("tab-head").hidden = b.dataset.tab !== "head";
    $("tab-diagrams").hidden = b.dataset.tab !== "diagrams";
  };
$("view-front").onclick = () => head && head.setView("front");
$("view-3q").onclick = () => head && head.setView("three-quarter");
$("own-head").onclick = () => { if (head) { sf.avatar = head.useOwn(); $("avatar-report").textContent = "speechface head: 12 of 12 names"; } };
$("avatar").onchange = (e) => { if (e.target.files[0]) loadAvatarFile(e.target.files[0]); };
$("head").addEventListener("dragover", (e) => { e.preventDefault(); $("head").classList.add("drop"); });
$("head").addEventListener("dragleave", () => $("head").classList.remove("drop"));
$("head").addEventListener("drop", (e) => {
  e.preventDefault(); $("head").classList.remove("drop");
  if (e.dataTransfer.files[0]) loadAvatarFile(e.dataTransfer.files[0]);
});
$("camera").onclick = () => previewCall().catch((e) => { sf.errors.push(String(e)); status("call preview: " + e.message); });
if (params.get("transparent") === "1") document.body.classList.add("transparent");
sf.headReady = setupHead();

const fromServerMic = params.get("source") === "mic";
$("start").onclick = fromServerMic ? watchServerMic : startMic;
if (fromServerMic) $("start").textContent = "Watch the server's microphone";
$("stop").onclick = stop;
$("file").onchange = (e) => { if (e.target.files[0]) playFile(e.target.files[0]); };
requestAnimationFrame(loop);
if (params.get("autostart") === "1") sf.headReady.then(fromServerMic ? watchServerMic : startMic);

