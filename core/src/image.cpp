#include "canomap/core/image.hpp"

#include <stb_image.h>
#include <stb_image_write.h>

#include <string>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"

namespace canomap {

void writePng(const std::filesystem::path& path, const RgbImage& image) {
  std::string bytes;
  auto append = [](void* context, void* data, int size) { static_cast<std::string*>(context)->append(static_cast<char*>(data), size); };
  if (!stbi_write_png_to_func(append, &bytes, image.width, image.height, 3, image.pixels.data(), image.width * 3))
    throw Error("cannot encode PNG " + path.string());
  writeFileAtomic(path, bytes);
}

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
