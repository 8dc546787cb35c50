#include "canomap/core/image.hpp"

#include <stb_image.h>
#include <stb_image_write.h>

#include <cmath>
#include <string>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"

namespace canomap {

// stb's write callback: the encoded bytes go into the std::string passed as its context.
static void appendToString(void* context, void* data, int size) { static_cast<std::string*>(context)->append(static_cast<char*>(data), size); }

double srgbToLinear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }
double linearToSrgb(double v) { return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055; }

std::string encodePng(const RgbImage& image) {
  std::string bytes;
  if (!stbi_write_png_to_func(appendToString, &bytes, image.width, image.height, 3, image.pixels.data(), image.width * 3))
    throw Error("cannot encode a " + std::to_string(image.width) + "x" + std::to_string(image.height) + " PNG");
  return bytes;
}

std::string encodeJpeg(const RgbImage& image, int quality) {
  std::string bytes;
  if (!stbi_write_jpg_to_func(appendToString, &bytes, image.width, image.height, 3, image.pixels.data(), quality))
    throw Error("cannot encode a " + std::to_string(image.width) + "x" + std::to_string(image.height) + " JPEG");
  return bytes;
}

void writePng(const std::filesystem::path& path, const RgbImage& image) { writeFileAtomic(path, encodePng(image)); }

RgbImage readPng(const std::filesystem::path& path) {
  const std::string bytes = readFile(path);
  int w = 0, h = 0, channels = 0;
  unsigned char* data = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<int>(bytes.size()), &w,
                                              &h, &channels, 3);
  if (!data) throw InputError(path, "", std::string("not a readable image: ") + stbi_failure_reason());
  RgbImage image(w, h);
  std::copy(data, data + size_t(w) * h * 3, image.pixels.begin());
  stbi_image_free(data);
  return image;
}

}  // namespace canomap

// ---- OpenImageIO formats ----------------------------------------------------------------
#include <OpenImageIO/imageio.h>

#include <filesystem>

namespace canomap {
namespace {

namespace fs = std::filesystem;

void writeWithOiio(const fs::path& path, int width, int height, OIIO::TypeDesc type, const void* data, bool exr_zip) {
  const fs::path tmp = temporaryPathFor(path);
  auto out = OIIO::ImageOutput::create(path.string());
  if (!out) throw Error("cannot write " + path.string() + ": " + OIIO::geterror());
  OIIO::ImageSpec spec(width, height, 1, type);
  if (exr_zip) spec.attribute("compression", "zip");
  // Identical pixels must make identical files (datasets are compared byte for byte): no timestamp.
  spec.attribute("DateTime", "");
  if (!out->open(tmp.string(), spec) || !out->write_image(type, data) || !out->close()) {
    const std::string why = out->geterror();
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error("cannot write " + path.string() + ": " + why);
  }
  fs::rename(tmp, path);
}

template <typename T>
Plane<T> readWithOiio(const fs::path& path, OIIO::TypeDesc type, int channel, bool require_native_type) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw InputError(path, "", "not a readable image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (channel >= spec.nchannels) throw InputError(path, "", "has " + std::to_string(spec.nchannels) + " channels, channel " + std::to_string(channel) + " requested");
  if (require_native_type && (spec.format != type || spec.nchannels != 1))
    throw InputError(path, "", "expected a one-channel " + std::string(type.c_str()) + " image, found " + std::to_string(spec.nchannels) + " x " + spec.format.c_str());
  Plane<T> plane(spec.width, spec.height);
  if (!in->read_image(0, 0, channel, channel + 1, type, plane.pixels.data()))
    throw InputError(path, "", "cannot decode: " + in->geterror());
  in->close();
  return plane;
}

}  // namespace

void writePngGray(const fs::path& path, const Plane<uint8_t>& image) {
  std::string bytes;
  if (!stbi_write_png_to_func(appendToString, &bytes, image.width, image.height, 1, image.pixels.data(), image.width))
    throw Error("cannot encode PNG " + path.string());
  writeFileAtomic(path, bytes);
}

Plane<uint8_t> readPngGray(const fs::path& path) {
  const std::string bytes = readFile(path);
  int w = 0, h = 0, channels = 0;
  unsigned char* data = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<int>(bytes.size()), &w,
                                              &h, &channels, 1);
  if (!data) throw InputError(path, "", std::string("not a readable image: ") + stbi_failure_reason());
  Plane<uint8_t> image(w, h);
  std::copy(data, data + size_t(w) * h, image.pixels.begin());
  stbi_image_free(data);
  return image;
}

void writePng16(const fs::path& path, const Plane<uint16_t>& image) {
  writeWithOiio(path, image.width, image.height, OIIO::TypeDesc::UINT16, image.pixels.data(), false);
}
Plane<uint16_t> readPng16(const fs::path& path) { return readWithOiio<uint16_t>(path, OIIO::TypeDesc::UINT16, 0, true); }
void writeExr(const fs::path& path, const Plane<float>& image) {
  writeWithOiio(path, image.width, image.height, OIIO::TypeDesc::FLOAT, image.pixels.data(), true);
}
void writeExr(const fs::path& path, const Plane<uint32_t>& image) {
  writeWithOiio(path, image.width, image.height, OIIO::TypeDesc::UINT32, image.pixels.data(), true);
}
Plane<float> readImageChannel(const fs::path& path, int channel) { return readWithOiio<float>(path, OIIO::TypeDesc::FLOAT, channel, false); }
Plane<uint32_t> readExrUint(const fs::path& path) { return readWithOiio<uint32_t>(path, OIIO::TypeDesc::UINT32, 0, true); }

std::pair<int, int> imageSize(const fs::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw InputError(path, "", "not a readable image: " + OIIO::geterror());
  const std::pair<int, int> size{in->spec().width, in->spec().height};
  in->close();
  return size;
}

}  // namespace canomap
