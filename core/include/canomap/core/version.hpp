#pragma once
namespace canomap {
const char* toolVersion();  // "canomap X.Y.Z"
}
