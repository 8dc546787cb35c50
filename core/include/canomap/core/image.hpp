// Images on disk: 8-bit RGB and grey PNG (stb from Debian's libstb), 16-bit PNG and EXR
// (OpenImageIO). Every write is atomic (temporary file + rename).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace canomap {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;  // row-major, 3 bytes per pixel
  RgbImage() = default;
  RgbImage(int w, int h, uint8_t fill = 255) : width(w), height(h), pixels(size_t(w) * h * 3, fill) {}
  uint8_t* at(int x, int y) { return pixels.data() + (size_t(y) * width + x) * 3; }
  const uint8_t* at(int x, int y) const { return pixels.data() + (size_t(y) * width + x) * 3; }
};

// The sRGB transfer function (IEC 61966-2-1) and its inverse, on [0, 1].
double srgbToLinear(double c);
double linearToSrgb(double v);

void writePng(const std::filesystem::path& path, const RgbImage& image);  // atomic
std::string encodePng(const RgbImage& image);                             // the PNG file's bytes
std::string encodeJpeg(const RgbImage& image, int quality);               // baseline JPEG, quality 1..100
RgbImage readPng(const std::filesystem::path& path);                      // PNG or JPEG; InputError if unreadable

// A single-channel image of any pixel type, row-major.
template <typename T>
struct Plane {
  int width = 0, height = 0;
  std::vector<T> pixels;
  Plane() = default;
  Plane(int w, int h, T fill = T{}) : width(w), height(h), pixels(size_t(w) * h, fill) {}
  T& at(int x, int y) { return pixels[size_t(y) * width + x]; }
  const T& at(int x, int y) const { return pixels[size_t(y) * width + x]; }
};

void writePngGray(const std::filesystem::path& path, const Plane<uint8_t>& image);
Plane<uint8_t> readPngGray(const std::filesystem::path& path);  // any PNG, converted to grey
void writePng16(const std::filesystem::path& path, const Plane<uint16_t>& image);
Plane<uint16_t> readPng16(const std::filesystem::path& path);  // InputError unless 16-bit grey
// EXR (ZIP compressed): float32, or uint32 for exact integer maps such as vertex ids.
void writeExr(const std::filesystem::path& path, const Plane<float>& image);
void writeExr(const std::filesystem::path& path, const Plane<uint32_t>& image);
// Channel `channel` of any image OpenImageIO reads, as float (EXR depth, PNG, ...).
Plane<float> readImageChannel(const std::filesystem::path& path, int channel = 0);
Plane<uint32_t> readExrUint(const std::filesystem::path& path);
// Width and height from the file's header alone (any format OpenImageIO reads); InputError if unreadable.
std::pair<int, int> imageSize(const std::filesystem::path& path);

}  // namespace canomap
