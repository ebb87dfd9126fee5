// speechface viewer: the AudioWorklet that turns the input into mono float PCM blocks for the
// WebSocket (posted to the page, which batches them into binary messages).
class SpeechfaceCapture extends AudioWorkletProcessor {
  process(inputs) {
    const input = inputs[0];
    if (input && input.length > 0 && input[0].length > 0) {
      const n = input[0].length;
      const mono = new Float32Array(n);
      for (let c = 0; c < input.length; c++) {
        const ch = input[c];
        for (let i = 0; i < n; i++) mono[i] += ch[i];
      }
      if (input.length > 1) for (let i = 0; i < n; i++) mono[i] /= input.length;
      this.port.postMessage(mono, [mono.buffer]);
    }
    return true;
  }
}
registerProcessor("speechface-capture", SpeechfaceCapture);
