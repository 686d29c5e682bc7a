#include "facetween/export/mp4.hpp"

#include <unistd.h>

#include <cstdio>
#include <random>
#include <system_error>
#include <vector>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include "facetween/core/error.hpp"

namespace facetween::exporter {
namespace fs = std::filesystem;

namespace {

std::string av_message(int code) {
    char buffer[AV_ERROR_MAX_STRING_SIZE] = {};
    av_strerror(code, buffer, sizeof buffer);
    return buffer;
}

fs::path temporary_beside(const fs::path& path) {
    static thread_local std::mt19937_64 rng{std::random_device{}() ^
                                            static_cast<std::uint64_t>(::getpid())};
    return path.parent_path() /
           fmt::format(".{}.tmp-{:012x}", path.filename().string(), rng() & 0xffffffffffffULL);
}

/// FFmpeg and x264 print banners and statistics at the info level; a library keeps quiet.
void quiet_ffmpeg_logs() {
    static const bool once = [] {
        if (av_log_get_level() == AV_LOG_INFO)
            av_log_set_level(AV_LOG_ERROR);
        return true;
    }();
    (void)once;
}

}  // namespace

struct Mp4Writer::State {
    fs::path path, temp;  // path: for messages
    AVFormatContext* format = nullptr;
    AVCodecContext* encoder = nullptr;
    AVStream* stream = nullptr;
    AVFrame* frame = nullptr;
    AVPacket* packet = nullptr;
    SwsContext* sws = nullptr;
    int sws_format = -1;
    std::vector<std::uint8_t> padded;  // frames padded to even size (odd sizes only)
    std::int64_t next_pts = 0;
    bool file_open = false;
    bool finished = false;  // renamed into place

    ~State() {
        sws_freeContext(sws);
        av_packet_free(&packet);
        av_frame_free(&frame);
        avcodec_free_context(&encoder);
        if (format) {
            if (file_open)
                avio_closep(&format->pb);
            avformat_free_context(format);
        }
        if (!finished && !temp.empty()) {
            std::error_code ec;
            fs::remove(temp, ec);
        }
    }

    [[noreturn]] void output_error(const std::string& what, int code) const {
        fail(ErrorKind::output, "cannot write {}: {}: {}", path.string(), what, av_message(code));
    }

    /// Sends `input` (nullptr: flush) to the encoder and writes every packet it returns.
    void encode(const AVFrame* input) {
        int rc = avcodec_send_frame(encoder, input);
        if (rc < 0)
            output_error("H.264 encoding failed", rc);
        while (true) {
            rc = avcodec_receive_packet(encoder, packet);
            if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF)
                return;
            if (rc < 0)
                output_error("H.264 encoding failed", rc);
            av_packet_rescale_ts(packet, encoder->time_base, stream->time_base);
            packet->stream_index = stream->index;
            rc = av_interleaved_write_frame(format, packet);  // takes the packet's reference
            if (rc < 0)
                output_error("writing a video packet failed", rc);
        }
    }
};

Mp4Writer::Mp4Writer(const fs::path& path, int width, int height, int fps,
                     const Mp4Options& options)
    : FrameWriter(path, width, height, fps, 16384, 240, "video"),
      state_(std::make_unique<State>()) {
    quiet_ffmpeg_logs();
    State& s = *state_;
    s.path = path;

    const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
    if (!codec)
        codec = avcodec_find_encoder(AV_CODEC_ID_H264);
    if (!codec)
        fail(ErrorKind::output,
             "cannot write {}: this FFmpeg has no H.264 encoder (install libx264)", path.string());

    s.temp = temporary_beside(path);
    int rc = avformat_alloc_output_context2(&s.format, nullptr, "mp4", s.temp.c_str());
    if (rc < 0 || !s.format)
        s.output_error("no MP4 muxer", rc);

    s.encoder = avcodec_alloc_context3(codec);
    s.frame = av_frame_alloc();
    s.packet = av_packet_alloc();
    if (!s.encoder || !s.frame || !s.packet)
        s.output_error("out of memory", AVERROR(ENOMEM));
    s.encoder->width = (width + 1) & ~1;
    s.encoder->height = (height + 1) & ~1;
    s.encoder->time_base = AVRational{1, fps};
    s.encoder->framerate = AVRational{fps, 1};
    s.encoder->pix_fmt = AV_PIX_FMT_YUV420P;
    s.encoder->gop_size = 2 * fps;
    s.encoder->thread_count = options.threads;
    s.encoder->color_range = AVCOL_RANGE_MPEG;
    s.encoder->colorspace = AVCOL_SPC_SMPTE170M;
    s.encoder->color_primaries = AVCOL_PRI_SMPTE170M;
    s.encoder->color_trc = AVCOL_TRC_SMPTE170M;
    if (s.format->oformat->flags & AVFMT_GLOBALHEADER)
        s.encoder->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;

    AVDictionary* codec_options = nullptr;
    if (std::string(codec->name) == "libx264") {
        av_dict_set(&codec_options, "preset", options.preset.c_str(), 0);
        av_dict_set(&codec_options, "crf", std::to_string(options.crf).c_str(), 0);
    }
    rc = avcodec_open2(s.encoder, codec, &codec_options);
    av_dict_free(&codec_options);
    if (rc < 0)
        s.output_error(fmt::format("cannot open the {} encoder", codec->name), rc);

    s.stream = avformat_new_stream(s.format, nullptr);
    if (!s.stream)
        s.output_error("cannot add a video stream", AVERROR(ENOMEM));
    s.stream->time_base = s.encoder->time_base;
    s.stream->avg_frame_rate = s.encoder->framerate;
    rc = avcodec_parameters_from_context(s.stream->codecpar, s.encoder);
    if (rc < 0)
        s.output_error("cannot set the stream parameters", rc);

    s.frame->format = s.encoder->pix_fmt;
    s.frame->width = s.encoder->width;
    s.frame->height = s.encoder->height;
    rc = av_frame_get_buffer(s.frame, 0);
    if (rc < 0)
        s.output_error("cannot allocate a frame", rc);

    rc = avio_open(&s.format->pb, s.temp.c_str(), AVIO_FLAG_WRITE);
    if (rc < 0)
        s.output_error("cannot create the file", rc);
    s.file_open = true;
    AVDictionary* muxer_options = nullptr;
    av_dict_set(&muxer_options, "movflags", "+faststart", 0);
    rc = avformat_write_header(s.format, &muxer_options);
    av_dict_free(&muxer_options);
    if (rc < 0)
        s.output_error("cannot write the MP4 header", rc);
}

Mp4Writer::~Mp4Writer() = default;

void Mp4Writer::add_frame(const Image& image) {
    State& s = *state_;
    const AVPixelFormat source_format = image.channels == 1   ? AV_PIX_FMT_GRAY8
                                        : image.channels == 3 ? AV_PIX_FMT_RGB24
                                                              : AV_PIX_FMT_RGBA;
    const int w = s.encoder->width, h = s.encoder->height;
    const std::uint8_t* source = image.pixels.data();
    int stride = static_cast<int>(image.row_stride());
    if (w != image.width || h != image.height) {
        // Pad to the even size by repeating the last column and row.
        const int c = image.channels;
        s.padded.resize(static_cast<std::size_t>(w) * h * c);
        for (int y = 0; y < h; ++y) {
            const std::uint8_t* row = image.at(0, std::min(y, image.height - 1));
            std::uint8_t* out = s.padded.data() + static_cast<std::size_t>(y) * w * c;
            std::copy(row, row + image.row_stride(), out);
            if (w != image.width)
                std::copy(row + (image.width - 1) * c, row + image.width * c,
                          out + image.width * c);
        }
        source = s.padded.data();
        stride = w * c;
    }
    s.sws = sws_getCachedContext(s.sws, w, h, source_format, w, h, AV_PIX_FMT_YUV420P, SWS_BILINEAR,
                                 nullptr, nullptr, nullptr);
    if (!s.sws)
        s.output_error("no RGB to YUV conversion", AVERROR(EINVAL));
    int rc = av_frame_make_writable(s.frame);
    if (rc < 0)
        s.output_error("cannot allocate a frame", rc);
    const std::uint8_t* planes[1] = {source};
    const int strides[1] = {stride};
    sws_scale(s.sws, planes, strides, 0, h, s.frame->data, s.frame->linesize);
    s.frame->pts = s.next_pts++;
    s.encode(s.frame);
}

void Mp4Writer::finish_file() {
    State& s = *state_;
    s.encode(nullptr);
    int rc = av_write_trailer(s.format);
    if (rc < 0)
        s.output_error("cannot write the MP4 index", rc);
    rc = avio_closep(&s.format->pb);
    s.file_open = false;
    if (rc < 0)
        s.output_error("cannot close the file", rc);
    std::error_code ec;
    fs::rename(s.temp, s.path, ec);
    if (ec)
        fail(ErrorKind::output, "cannot write {}: {}", s.path.string(), ec.message());
    s.finished = true;
}

}  // namespace facetween::exporter
