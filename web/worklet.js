// speechface viewer: the AudioWorklet that turns the input into mono float PCM blocks for the
// WebSocket (posted to the page, which batches them into binary messages). One Float32Array, made
// once, posted by structured clone (a copy into the browser's message): nothing allocated a quantum.
class SpeechfaceCapture extends AudioWorkletProcessor {
  process(inputs) {
    const input = inputs[0];
    if (input && input.length > 0 && input[0].length > 0) {
      const n = input[0].length;
      if (!this.mono || this.mono.length !== n) this.mono = new Float32Array(n);
      const mono = this.mono;
      mono.set(input[0]);
      for (let c = 1; c < input.length; c++) {
        const ch = input[c];
        for (let i = 0; i < n; i++) mono[i] += ch[i];
      }
      if (input.length > 1) for (let i = 0; i < n; i++) mono[i] /= input.length;
      this.port.postMessage(mono);
    }
    return true;
  }
}
registerProcessor("speechface-capture", SpeechfaceCapture);
