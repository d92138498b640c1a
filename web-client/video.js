// video.js: the frames of an H.264 connection (docs/protocol.md, "Codecs"),
// decoded with WebCodecs' VideoDecoder. Each H.264 frame is one Annex-B
// access unit predicted from the one before, so every unit is decoded, in
// the order it came, whether or not it is shown; a decoder that lost its
// place (an error, a predicted frame before any IDR) asks for a keyframe.
// probeH264() says whether this browser decodes H.264 at all: the view asks
// the server for JPEG otherwise.

// The profile the server codes (High, level 4.0) for the support check.
export const H264_PROBE = "avc1.640028";

/**
 * Whether this browser decodes H.264 through WebCodecs.
 * @returns {Promise<{supported: boolean, reason: string}>} reason: why not
 */
export async function probeH264() {
    if (typeof VideoDecoder !== "function" || typeof EncodedVideoChunk !== "function") {
        return {supported: false,
            reason: "no WebCodecs VideoDecoder here (an old browser, or not a secure context)"};
    }
    try {
        const result = await VideoDecoder.isConfigSupported(
            {codec: H264_PROBE, optimizeForLatency: true});
        return result && result.supported
            ? {supported: true, reason: ""}
            : {supported: false, reason: `VideoDecoder does not support ${H264_PROBE}`};
    } catch (error) {
        return {supported: false, reason: String(error && error.message || error)};
    }
}

/**
 * The RFC 6381 codec string of the SPS in an Annex-B unit ("avc1.64001f"),
 * or null when it holds none.
 * @param {Uint8Array} bytes
 * @returns {string|null}
 */
export function codecStringOf(bytes) {
    for (let i = 0; i + 6 < bytes.length; i += 1) {
        if (bytes[i] === 0 && bytes[i + 1] === 0 && bytes[i + 2] === 1 &&
            (bytes[i + 3] & 0x1f) === 7) {
            const hex = (v) => v.toString(16).padStart(2, "0");
            return `avc1.${hex(bytes[i + 4])}${hex(bytes[i + 5])}${hex(bytes[i + 6])}`;
        }
    }
    return null;
}

/**
 * @typedef {object} VideoCallbacks
 * @property {(frame: object, picture: VideoFrame) => void} output  a frame's
 *     picture, in decoding order; the callee closes it
 * @property {(frame: object) => void} dropped  a frame that gives no picture
 *     (not decodable: its reference is missing, or the decoder failed)
 * @property {() => void} needKeyframe  the next H.264 frame should be an IDR
 * @property {() => void} unsupported  this page cannot decode H.264 at all
 *     (no VideoDecoder: WebCodecs needs a secure context)
 */

export class VideoFrames {
    /** @param {VideoCallbacks} callbacks */
    constructor(callbacks) {
        this._callbacks = callbacks;
        this._decoder = null;
        this._codec = null;
        this._synced = false;   // an IDR has been decoded since the last reset
        this._sequence = 0;
        this._pending = new Map(); // chunk timestamp -> frame message
        /** The codec string the decoder is configured with, or "". */
        this.codec = "";
        /** Frames decoded and units given up on. */
        this.decoded = 0;
        this.errors = 0;
    }

    /** Units handed to the decoder that have not given their picture yet. */
    get queued() {
        return this._pending.size;
    }

    /**
     * Decodes one H.264 frame: its message and its access unit.
     * @param {object} frame
     * @param {ArrayBuffer} buffer
     */
    decode(frame, buffer) {
        const bytes = new Uint8Array(buffer);
        if (typeof VideoDecoder !== "function" || typeof EncodedVideoChunk !== "function") {
            this._callbacks.dropped(frame);
            this._callbacks.unsupported();
            return;
        }
        if (frame.keyframe) {
            const codec = codecStringOf(bytes);
            if (!codec) {
                this._fail(frame, "an IDR without its SPS");
                return;
            }
            if (!this._decoder || this._decoder.state === "closed" || codec !== this._codec) {
                this._open(codec);
            }
            this._synced = true;
        } else if (!this._synced || !this._decoder || this._decoder.state !== "configured") {
            // Predicted from a frame this decoder never had.
            this._callbacks.dropped(frame);
            this._callbacks.needKeyframe();
            return;
        }
        this._sequence += 1;
        const timestamp = this._sequence;
        this._pending.set(timestamp, frame);
        try {
            this._decoder.decode(new EncodedVideoChunk({
                type: frame.keyframe ? "key" : "delta",
                timestamp,
                data: bytes,
            }));
        } catch (error) {
            this._pending.delete(timestamp);
            this._fail(frame, error);
        }
    }

    /** Closes the decoder; frames still queued give no picture. */
    close() {
        this._reset();
    }

    _open(codec) {
        this._reset();
        const decoder = new VideoDecoder({
            output: (picture) => {
                const frame = this._pending.get(picture.timestamp);
                this._pending.delete(picture.timestamp);
                if (decoder !== this._decoder || !frame) {
                    picture.close();
                    return;
                }
                this.decoded += 1;
                this._callbacks.output(frame, picture);
            },
            error: (error) => {
                if (decoder === this._decoder) {
                    this._fail(null, error);
                }
            },
        });
        // No description: the units are Annex B, their SPS and PPS in band.
        decoder.configure({codec, optimizeForLatency: true});
        this._decoder = decoder;
        this._codec = codec;
        this.codec = codec;
    }

    _reset() {
        const decoder = this._decoder;
        this._decoder = null;
        this._synced = false;
        for (const frame of this._pending.values()) {
            this._callbacks.dropped(frame);
        }
        this._pending.clear();
        if (decoder && decoder.state !== "closed") {
            try {
                decoder.close();
            } catch {
                // closed by an error meanwhile
            }
        }
    }

    _fail(frame, error) {
        this.errors += 1;
        console.warn("marion: an H.264 frame did not decode; asking for a keyframe:", error);
        if (frame) {
            this._callbacks.dropped(frame);
        }
        this._reset();
        this._callbacks.needKeyframe();
    }
}
